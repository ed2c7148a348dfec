//! Must not compile against a core built without `internals`: `law::impedance` is private
//! outside the crate (error E0603). Checked by tools/visibility/check.sh.
#![no_std]

pub fn law_directly() -> usize {
    let f = contactus_core::law::impedance;
    core::mem::size_of_val(&f)
}
