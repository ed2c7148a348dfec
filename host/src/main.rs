//! The `contactus` binary; see the library's [`contactus::main`].
#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    contactus::main()
}
