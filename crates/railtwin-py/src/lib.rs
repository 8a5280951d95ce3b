//! `railtwin._core`: the only cdylib of the workspace. Thin: convert, call the pure-Rust cores
//! with the GIL released, convert back; errors mapped in `error.rs`.
#![allow(unsafe_code)] // PyO3's macros expand to unsafe FFI glue.

mod contact;
mod convert;
mod error;
mod ltd;
mod post;
mod track;
mod twin;
mod twin_ard;
mod wagon;

use pyo3::prelude::*;

/// Names of the LTD integrators `ltd_simulate` accepts (`ltd_core::integrator::Method`), in the
/// order the documentation lists them; the first is the default.
pub const LTD_INTEGRATORS: [&str; 5] = ["rkc", "rk4", "ros2", "ros2_adaptive", "dopri5"];

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The constants the cores compute with, so that Python uses the same numbers
    // (railtwin.constants mirrors them for imports without the compiled core).
    m.add("GRAVITY_MPS2", ltd_core::resistance::G_MPS2)?;
    m.add(
        "CONTACT_POINT_DISTANCE_M",
        ltd_core::track::CONTACT_POINT_DISTANCE_M,
    )?;
    m.add("LTD_INTEGRATORS", LTD_INTEGRATORS)?;
    track::register(m)?;
    ltd::register(m)?;
    contact::register(m)?;
    wagon::register(m)?;
    post::register(m)?;
    twin::register(m)?;
    twin_ard::register(m)?;
    Ok(())
}
