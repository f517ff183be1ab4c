//! The drop-in form (`../drive.toml`, with `[sensors]` and `[pwm]`): the PWM interrupt hands
//! the controller its ADC and encoder readings and writes back the three compare values.
//! There is no conversion to write: the offsets, gains, Clarke and Park, the angle and the
//! speed from the encoder, the modulation and the timer scaling are in the generated step,
//! in fixed point; a reading out of range saturates and sets a bit of `status`.

include!(concat!(env!("OUT_DIR"), "/pm270drive.rs"));

use pm270drive::{step, Inputs, State};

/// The body of the PWM-synchronous interrupt (20 kHz, at the counter's valley): the two
/// phase-current and the DC-link ADC results, the encoder counter and the torque command (Nm; converted and
/// saturated caller side, the step itself has no floating point) in; the timer's
/// compare values for phases a, b, c and the status word (0: every reading in range) out.
pub fn on_pwm_interrupt(
    state: &mut State,
    adc: [u16; 3],
    encoder: u16,
    torque_nm: f32,
) -> ([u32; 3], u32) {
    let inputs = Inputs {
        ia_counts: Inputs::ia_counts_from_raw(adc[0].into()),
        ib_counts: Inputs::ib_counts_from_raw(adc[1].into()),
        vdc_counts: Inputs::vdc_counts_from_raw(adc[2].into()),
        encoder_count: Inputs::encoder_count_from_raw(encoder.into()),
        torque_ref: Inputs::torque_ref_from_si(torque_nm),
    };
    let out = step(state, &inputs);
    let cmp = [out.cmp_a, out.cmp_b, out.cmp_c].map(|c| c.to_num::<u32>());
    (cmp, out.status)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_values_are_centred_and_a_bad_reading_is_flagged() {
        let mut s = State::reset();
        let (cmp, status) = on_pwm_interrupt(&mut s, [2048, 2048, 3200], 0, 0.0);
        assert_eq!(status, 0);
        // space-vector PWM centres the phases: (max + min) / 2 is half of timer_top = 4250
        let (mx, mn) = (cmp.iter().max().unwrap(), cmp.iter().min().unwrap());
        assert!((mx + mn).abs_diff(4250) <= 2, "{cmp:?}");
        // a 16-bit reading from a 12-bit ADC: saturated at 4095 and reported, never wrapped
        let (_, status) = on_pwm_interrupt(&mut s, [65535, 2048, 3200], 0, 0.0);
        assert_eq!(status & 1, 1, "status {status:#x}");
    }
}
