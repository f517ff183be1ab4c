//! The plant: a smooth FEA machine, an inverter and sensors, written from the physics and
//! independent of the controller.
//!
//! Owns: the plant's flux interpolant ([`flux`]: not-a-knot bicubic splines in current,
//! trigonometric interpolation in theta, exact derivatives, linear continuation outside the
//! grid, the mismatch knobs), the machine's dq dynamics under RK4 ([`machine`]), the inverter
//! (SVM with the hexagon or circle limit, dead time, device drop) and the frame transforms
//! ([`inverter`]), the current sensors and the encoder ([`sensors`]).
//!
//! Must not: use the controller's model or code: not `model::BehaviorModel` or its derived
//! tables, not `model::Grid3::interp_pos` or any other interpolation of `model`, not the IR,
//! `build`, `quantize`, `interp`, `reference` or the back ends. It reads only the raw data
//! containers [`pmsmc::model::FluxMap`], its axes and grids. It does no I/O, and nothing in
//! it panics on user data (bad parameters are [`pmsmc::error::Diagnostic`]s).
//!
//! # Conventions
//! - Currents peak, amplitude-invariant dq, A; voltages peak phase, V; flux Vs; torque Nm.
//! - `theta`: electrical rotor angle, rad, in the frame of the tables (the FEA's theta_el;
//!   for PM270L8 the no-load flux lies on +d). `omega`: electrical rad/s.
//! - Park: `x_d + j x_q = (x_alpha + j x_beta) e^{-j theta}`, amplitude-invariant Clarke,
//!   `x_a = x_d cos theta - x_q sin theta`; `J psi = (-psi_q, psi_d)`. Checked against the
//!   PM270L8 CSV's phase and dq columns in the tests.
//! - The machine's state is the dq current; `v = R i + Linc di/dt + omega dpsi/dtheta +
//!   omega J psi`.
//!
//! # A loop driver's sample k (the driver, not this module, owns the order)
//! ```text
//! let meas = sensors.measure(&sample_k);              // quantized id, iq, theta at t_k
//! let v_k  = controller(meas);                        // dq command computed from them
//! // v_k applies over [t_k+1, t_k+2) with one sample of delay: modulate it at the middle
//! let m_k  = inverter.modulate(v_k, meas.theta + 1.5 * omega * ts);
//! let m    = delay.push(m_k);                         // Delay::new(1, Modulation::zero()): m_k-1
//! let sample_k1 = machine.step(&inverter.applied(&m)); // applies m over [t_k, t_k+1)
//! ```

pub mod flux;
pub mod inverter;
pub mod machine;
pub mod sensors;

pub use flux::{EvalCache, FluxInterp, FluxPoint, FluxScale};
pub use inverter::{
    abc_to_dq, clarke, dq_to_abc, inverse_clarke, inverse_park, inverse_park_at, park, park_at,
    Applied, Delay, Inverter, InverterParams, Limit, Modulation,
};
pub use machine::{
    AlphaBetaHold, Angle, DqHold, Machine, MachineParams, MachineSample, VoltageSource,
};
pub use sensors::{
    CurrentSensorParams, EncoderParams, Measurement, SensedPhases, SensorParams, Sensors,
};

#[cfg(test)]
mod tests;
