//! The `contactus` command line, built in this package so its tests can run it as a process.
#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    contactus::main()
}
