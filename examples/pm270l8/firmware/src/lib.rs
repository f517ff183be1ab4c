//! A firmware-style crate: the PM270L8 controller compiled by pmsmc in `build.rs`, and a
//! small wrapper showing how an interrupt handler feeds it.
//!
//! The generated module [`pm270`] is all integer code: `pm270::step(&mut state, &inputs)`
//! takes `fixed` numbers in the formats listed in [`pm270::format`]. This crate's
//! [`Controller`] converts the board's measurements (ADC counts, encoder counts, rpm, mN m)
//! into those formats with constants computed at compile time from the `*_FRAC` values, so
//! a change of the spec that moves a format needs no edit here; the generated `*_from_raw`
//! saturate a value beyond a field's format (it never wraps).
//!
//! ```ignore
//! static CTL: Mutex<RefCell<Controller>> = Mutex::new(RefCell::new(Controller::new()));
//!
//! #[interrupt]
//! fn ADC1_2() {
//!     // 20 kHz, synchronous with the PWM (sampling.period_s = 50 us in the spec).
//!     let m = Measurements { id_counts, iq_counts, encoder, speed_rpm, torque_cmd_mnm };
//!     let v = critical_section::with(|cs| CTL.borrow_ref_mut(cs).on_sample(&m));
//!     pwm.set_dq_voltage_mv(v.vd_mv, v.vq_mv, encoder);
//! }
//! ```

#![cfg_attr(not(test), no_std)]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/pm270.rs"));

/// The drop-in form: counts in, compare values out (no conversions written by hand).
pub mod drive;

use pm270::format;
/// `x` saturated to `i32`.
const fn sat32(x: i64) -> i32 {
    if x > i32::MAX as i64 {
        i32::MAX
    } else if x < i32::MIN as i64 {
        i32::MIN
    } else {
        x as i32
    }
}

/// `floor(x / 2^s + 1/2)`: round to nearest, ties up.
const fn round_shr(x: i64, s: u32) -> i64 {
    if s == 0 {
        x
    } else {
        (x >> s) + ((x >> (s - 1)) & 1)
    }
}

/// `x` from `from` fraction bits to `to` (rounded to nearest when bits are dropped).
const fn rescale(x: i64, from: i32, to: i32) -> i64 {
    if to >= from {
        x * (1i64 << (to - from))
    } else {
        round_shr(x, (from - to) as u32)
    }
}

/// The board: example values (a real board has its own).
pub mod board {
    /// Pole pairs of the machine (`machine.pole_pairs` in the spec).
    pub const POLE_PAIRS: u32 = 4;
    /// Current sensing: amperes per ADC count, as the fraction `NUM / DEN`
    /// (here +-300 A over +-2048 counts of a 12-bit converter).
    pub const AMPS_PER_COUNT_NUM: i64 = 300;
    /// See [`AMPS_PER_COUNT_NUM`].
    pub const AMPS_PER_COUNT_DEN: i64 = 2048;
    /// Resolution of the rotor-position encoder, bits per mechanical revolution.
    pub const ENCODER_BITS: u32 = 14;
    /// Binary electrical angle of encoder count 0 in the frame of the FEA tables
    /// (found by the usual alignment test; 0 for this example).
    pub const ENCODER_OFFSET: u32 = 0;
}

/// Extra fraction bits of the conversion factors below: `raw = (x * K) >> SCALE_BITS`.
const SCALE_BITS: u32 = 16;

/// `round(num / den * 2^shift)` for `num, den > 0`, evaluated at compile time; fails the
/// build (instead of overflowing) when a format change pushes it out of range.
const fn factor(num: i64, den: i64, shift: i32) -> i64 {
    assert!(
        shift >= 0 && shift < 63,
        "conversion factor: shift out of range"
    );
    assert!(num < (1i64 << (62 - shift)), "conversion factor: overflow");
    ((num << shift) + den / 2) / den
}

/// pi as a rational number, good to 2e-10 (no floating point anywhere in this crate).
const PI_NUM: i64 = 103_993;
const PI_DEN: i64 = 33_102;

/// ADC count -> raw `Inputs::id` / `Inputs::iq`.
const K_ID: i64 = factor(
    board::AMPS_PER_COUNT_NUM,
    board::AMPS_PER_COUNT_DEN,
    format::ID_FRAC + SCALE_BITS as i32,
);
const K_IQ: i64 = factor(
    board::AMPS_PER_COUNT_NUM,
    board::AMPS_PER_COUNT_DEN,
    format::IQ_FRAC + SCALE_BITS as i32,
);
/// Mechanical rpm -> raw electrical rad/s: `2 pi p / 60`.
const K_OMEGA: i64 = factor(
    2 * PI_NUM * board::POLE_PAIRS as i64,
    60 * PI_DEN,
    format::OMEGA_FRAC + SCALE_BITS as i32,
);
/// mN m -> raw N m.
const K_TORQUE: i64 = factor(1, 1000, format::TORQUE_REF_FRAC + SCALE_BITS as i32);

/// One sample of the board's measurements and the torque command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Measurements {
    /// d-axis current in ADC counts (offset removed, after the firmware's Clarke and Park
    /// transforms).
    pub id_counts: i32,
    /// q-axis current in ADC counts, likewise.
    pub iq_counts: i32,
    /// Rotor position, encoder counts (`board::ENCODER_BITS` per mechanical revolution).
    pub encoder: u32,
    /// Mechanical speed, rpm.
    pub speed_rpm: i32,
    /// Torque command, mN m.
    pub torque_cmd_mnm: i32,
}

/// The dq voltage command of one sample, in mV.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VoltageCommand {
    /// d-axis voltage, mV.
    pub vd_mv: i32,
    /// q-axis voltage, mV.
    pub vq_mv: i32,
}

/// `(x * k) >> SCALE_BITS`, rounded: a raw value of the input's format in 64 bits, which the
/// generated `*_from_raw` saturates to the field (never wraps).
#[inline]
fn convert(x: i32, k: i64) -> i64 {
    round_shr(x as i64 * k, SCALE_BITS)
}

impl Measurements {
    /// The controller's raw inputs. Out-of-range values need no care here: the controller
    /// clamps every input to the range the spec declares.
    pub fn to_inputs(&self) -> pm270::Inputs {
        // Electrical angle = pole pairs x mechanical angle; u32 wrap-around is one turn.
        let mech = self.encoder << (32 - board::ENCODER_BITS);
        let theta = mech
            .wrapping_mul(board::POLE_PAIRS)
            .wrapping_add(board::ENCODER_OFFSET);
        pm270::Inputs {
            id: pm270::Inputs::id_from_raw(convert(self.id_counts, K_ID)),
            iq: pm270::Inputs::iq_from_raw(convert(self.iq_counts, K_IQ)),
            theta: pm270::Inputs::theta_from_raw(theta as i64),
            omega: pm270::Inputs::omega_from_raw(convert(self.speed_rpm, K_OMEGA)),
            torque_ref: pm270::Inputs::torque_ref_from_raw(convert(self.torque_cmd_mnm, K_TORQUE)),
        }
    }
}

/// The controller of one motor: the generated step plus its state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Controller {
    state: pm270::State,
}

impl Default for Controller {
    fn default() -> Self {
        Self::new()
    }
}

impl Controller {
    /// A controller in its reset state (usable in a `static`).
    pub const fn new() -> Controller {
        Controller {
            state: pm270::State::reset(),
        }
    }

    /// Back to the reset state (e.g. after a fault, before re-enabling the PWM).
    pub fn reset(&mut self) {
        self.state = pm270::State::reset();
    }

    /// Run one step on a sample: call from the ADC/PWM interrupt, once per sampling period.
    /// Constant time, no allocation, no floating point.
    pub fn on_sample(&mut self, m: &Measurements) -> VoltageCommand {
        let out = pm270::step(&mut self.state, &m.to_inputs());
        VoltageCommand {
            vd_mv: sat32(rescale(
                out.vd.to_bits() as i64 * 1000,
                format::OUT_VD_FRAC,
                0,
            )),
            vq_mv: sat32(rescale(
                out.vq.to_bits() as i64 * 1000,
                format::OUT_VQ_FRAC,
                0,
            )),
        }
    }

    /// The raw state, for logging.
    pub fn state(&self) -> &pm270::State {
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measurements_convert_to_the_input_formats() {
        let m = Measurements {
            id_counts: -1024,
            iq_counts: 1024,
            encoder: 1 << 12,
            speed_rpm: 1000,
            torque_cmd_mnm: 100_000,
        };
        let i = m.to_inputs();
        let value = |raw: i32, frac: i32| raw as i64 as f64 / (frac as f64).exp2();
        assert!((value(i.id.to_bits(), format::ID_FRAC) + 150.0).abs() < 1e-6);
        assert!((value(i.iq.to_bits(), format::IQ_FRAC) - 150.0).abs() < 1e-6);
        let omega = 1000.0 * 2.0 * std::f64::consts::PI / 60.0 * 4.0;
        assert!(
            (value(i.omega.to_bits(), format::OMEGA_FRAC) - omega).abs() < 1e-5,
            "{}",
            value(i.omega.to_bits(), format::OMEGA_FRAC)
        );
        assert!((value(i.torque_ref.to_bits(), format::TORQUE_REF_FRAC) - 100.0).abs() < 1e-6);
        // A quarter mechanical turn is one electrical turn with 4 pole pairs.
        assert_eq!(i.theta.to_bits(), 0);
        let m = Measurements {
            encoder: 1 << 9,
            ..m
        };
        assert_eq!(m.to_inputs().theta.to_bits(), 1 << 29); // 1/32 turn mechanical = 1/8 electrical
    }

    #[test]
    fn out_of_range_current_saturates_and_is_flagged() {
        // 2047 counts = 300 A, beyond the declared id range [-250, 50] A: clamped and flagged
        let m = Measurements {
            id_counts: 2047,
            ..Default::default()
        };
        let mut s = pm270::State::reset();
        let o = pm270::step(&mut s, &m.to_inputs());
        assert_eq!(o.status, pm270::status::ID);
        // far beyond the format (i64 raw): saturates, never wraps to a negative current
        assert_eq!(
            pm270::Inputs::id_from_raw(1 << 40),
            pm270::Inputs::id_from_raw(i64::MAX)
        );
        assert!(pm270::Inputs::id_from_raw(1 << 40).to_bits() > 0);
        let o = pm270::step(&mut s, &Measurements::default().to_inputs());
        assert_eq!(o.status, 0);
    }

    #[test]
    fn controller_runs_from_reset() {
        let mut c = Controller::new();
        let mut v = VoltageCommand::default();
        for _ in 0..100 {
            v = c.on_sample(&Measurements {
                speed_rpm: 500,
                torque_cmd_mnm: 50_000,
                ..Default::default()
            });
        }
        // The voltage command stays inside the inverter's circle, 800 V / sqrt(3).
        let mag2 = (v.vd_mv as i64).pow(2) + (v.vq_mv as i64).pow(2);
        assert!(mag2 <= 461_881i64.pow(2) + 10, "{v:?}");
        c.reset();
        assert_eq!(*c.state(), pm270::State::reset());
    }
}
