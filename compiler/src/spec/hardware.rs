//! The sections about the hardware the controller runs on and talks to: `[target]` (a profile
//! or a generic word length, the table storage), `[hls]` (the FPGA target), `[sensors]` (ADC
//! and encoder counts in, checked against the declared ranges) and `[pwm]` (compare values
//! out).

use super::load::Cx;
use super::raw::*;
use super::target::{profile, profile_names};
use super::*;
use crate::error::Result;

/// The instruction set of `[target]`: name, word bits, 32x32 -> 64 multiply, divide, FPU.
type Isa = (String, u32, bool, bool, bool);

impl Cx<'_> {
    /// `[target]`: the instruction set, then how tables are stored.
    pub(super) fn target(&self, t: &RawTarget) -> Result<Target> {
        let (name, word_bits, mul_64, hardware_divide, fpu) = self.instruction_set(t)?;
        let table_bits = match t.table_bits {
            Some(tb) => {
                if !matches!(tb, 8 | 16 | 32) {
                    return Err(self.err(
                        "target.table_bits",
                        format!("expected 8, 16 or 32, got {tb}"),
                    ));
                }
                if tb > word_bits as i64 {
                    return Err(self.err(
                        "target.table_bits",
                        format!("table_bits = {tb} exceeds the target's word_bits = {word_bits}"),
                    ));
                }
                tb as u32
            }
            None => DEFAULT_TABLE_BITS.min(word_bits),
        };
        let optimize = self.choice(
            t.optimize.as_ref(),
            "target.optimize",
            &[("size", Optimize::Size), ("speed", Optimize::Speed)],
            Optimize::Size,
        )?;
        let table_bytes_max = match t.table_bytes_max {
            Some(b) if b <= 0 => {
                return Err(self.err(
                    "target.table_bytes_max",
                    format!("expected a number of bytes > 0, got {b}"),
                ))
            }
            b => b.map(|b| b as usize),
        };
        let tables = self.choice(
            t.tables.as_ref(),
            "target.tables",
            &[
                ("auto", TableForms::Auto),
                ("grid", TableForms::Grid),
                ("raw", TableForms::Raw),
            ],
            TableForms::Auto,
        )?;
        Ok(Target {
            name,
            word_bits,
            table_bits,
            mul_64,
            hardware_divide,
            fpu,
            optimize,
            table_bytes_max,
            tables,
        })
    }

    /// Exactly one of `target.profile` (which sets the instruction set) and
    /// `target.word_bits` (a generic target with the flags given).
    fn instruction_set(&self, t: &RawTarget) -> Result<Isa> {
        let known = profile_names().join(", ");
        match (&t.profile, t.word_bits) {
            (Some(p), None) => {
                for (flag, key) in [
                    (t.mul_64, "mul_64"),
                    (t.hardware_divide, "hardware_divide"),
                    (t.fpu, "fpu"),
                ] {
                    if flag.is_some() {
                        return Err(self.err(
                            &format!("target.{key}"),
                            format!(
                                "`{key}` is set by the profile \"{p}\"; remove it, or replace the \
                                 profile by `word_bits` for a generic target"
                            ),
                        ));
                    }
                }
                match profile(p)? {
                    Some(pr) => Ok((pr.name, pr.word_bits, pr.mul_64, pr.hardware_divide, pr.fpu)),
                    None => Err(self.err(
                        "target.profile",
                        format!("unknown target profile \"{p}\"; known profiles: {known}"),
                    )),
                }
            }
            (None, Some(wb)) => {
                if wb != 16 && wb != 32 {
                    return Err(
                        self.err("target.word_bits", format!("expected 16 or 32, got {wb}"))
                    );
                }
                let flag = |f: Option<bool>| f.unwrap_or(false);
                Ok((
                    "generic".to_string(),
                    wb as u32,
                    flag(t.mul_64),
                    flag(t.hardware_divide),
                    flag(t.fpu),
                ))
            }
            (Some(_), Some(_)) => Err(self.err(
                "target.word_bits",
                "`word_bits` conflicts with `profile` (the profile sets the word length); keep one",
            )),
            (None, None) => Err(self.err_at(
                "target",
                "target.profile",
                format!(
                    "expected `profile = \"<name>\"` (one of {known}) or `word_bits = 16` or `32`"
                ),
            )),
        }
    }

    /// `[hls]`: the FPGA target of `--target hls`; what is not given is [`Hls::default`]'s
    /// (throughput) or [`Hls::area`]'s.
    pub(super) fn hls(&self, h: &RawHls) -> Result<Hls> {
        let d = Hls::default();
        let part = match &h.part {
            Some(s) => {
                let ok = !s.is_empty()
                    && s.len() <= 64
                    && s.chars()
                        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
                if !ok {
                    return Err(self.err(
                        "hls.part",
                        "expected an FPGA part name of letters, digits, `-`, `_` and `.`, at most 64 characters (e.g. \"xczu7ev-ffvc1156-2-e\")",
                    ));
                }
                s.clone()
            }
            None => d.part,
        };
        let clock_mhz = self.opt_num(
            h.clock_mhz,
            d.clock_mhz,
            "hls.clock_mhz",
            |x| x > 0.0 && x <= 1000.0,
            "a clock frequency in MHz, > 0 and <= 1000",
        )?;
        let setting = self.choice(
            h.setting.as_ref(),
            "hls.setting",
            &[
                ("throughput", HlsSetting::Throughput),
                ("area", HlsSetting::Area),
            ],
            d.setting,
        )?;
        let area = Hls::area(HLS_DEFAULT_MULTIPLIERS);
        let ii = match h.ii {
            Some(x) => Some(self.int(
                x,
                "hls.ii",
                1,
                100_000,
                "an initiation interval in clock cycles",
            )? as u32),
            None if setting == HlsSetting::Throughput => d.ii,
            None => area.ii,
        };
        let multipliers_max = match (h.multipliers_max, setting) {
            (Some(x), HlsSetting::Area) => Some(self.int(x, "hls.multipliers_max", 1, 1024, "a number of multipliers")? as u32),
            (Some(_), HlsSetting::Throughput) => {
                return Err(self.err(
                    "hls.multipliers_max",
                    "`multipliers_max` limits the multipliers of setting = \"area\"; the throughput setting gives every product its own; set `setting = \"area\"` or remove the key",
                ))
            }
            (None, HlsSetting::Area) => area.multipliers_max,
            (None, HlsSetting::Throughput) => d.multipliers_max,
        };
        Ok(Hls {
            part,
            clock_mhz,
            setting,
            ii,
            multipliers_max,
        })
    }

    /// `[pwm]`: compare values of the current controller's voltage; the modulator sets the
    /// voltage limit, so `inverter.limit` does not apply.
    pub(super) fn pwm(&self, p: &RawPwm, inverter: &RawInverter, emit: Emit) -> Result<Pwm> {
        if inverter.limit.is_some() {
            return Err(self.err(
                "inverter.limit",
                "with [pwm] the modulator sets the voltage limit (the hexagon for modulation = \"svm\", the circle Vdc/2 for \"sine\"); remove `inverter.limit`",
            ));
        }
        if !emit.current {
            return Err(self.err(
                "pwm.timer_top",
                "[pwm] turns the current controller's voltage into compare values, but controller.emit has no \"current\"; add it or remove [pwm]",
            ));
        }
        let top = p.timer_top;
        if !(2..=1 << 20).contains(&top) {
            return Err(self.err(
                "pwm.timer_top",
                format!(
                    "expected the timer's auto-reload value from 2 to {}, got {top}",
                    1 << 20
                ),
            ));
        }
        let alignment = self.choice(
            p.alignment.as_ref(),
            "pwm.alignment",
            &[("center", Alignment::Center), ("edge", Alignment::Edge)],
            Alignment::Center,
        )?;
        let modulation = self.choice(
            p.modulation.as_ref(),
            "pwm.modulation",
            &[("svm", Modulation::Svm), ("sine", Modulation::Sine)],
            Modulation::Svm,
        )?;
        Ok(Pwm {
            timer_top: top as u32,
            alignment,
            modulation,
        })
    }

    /// `[sensors]`, checked against the declared ranges: the ADC must read the largest
    /// declared current, and the encoder's count difference per sample must stay below a
    /// quarter revolution at the largest declared speed (else the speed is ambiguous).
    pub(super) fn sensors(
        &self,
        x: &RawSensors,
        ranges: &Ranges,
        pole_pairs: u32,
        ts: f64,
        vdc: f64,
    ) -> Result<Sensors> {
        let (phases, adc_bits, a_per_count, offset_counts) = self.current_adc(x)?;
        let encoder_counts = self.int(
            x.encoder_counts,
            "sensors.encoder_counts",
            4,
            1 << 24,
            "encoder counts per mechanical revolution",
        )? as u32;
        let encoder_offset = match x.encoder_offset_counts {
            Some(v) => self.int(
                v,
                "sensors.encoder_offset_counts",
                0,
                encoder_counts as i64 - 1,
                "the count where the electrical angle is 0",
            )? as u32,
            None => 0,
        };
        let speed_filter_s = self.num(
            x.speed_filter_s,
            "sensors.speed_filter_s",
            |t| (0.0..=10.0).contains(&t),
            "a filter time constant in s, 0 (no filter) to 10",
        )?;
        let dc_link = self.dc_link_sensor(x, adc_bits, vdc)?;
        let s = Sensors {
            phases,
            adc_bits,
            a_per_count,
            offset_counts,
            encoder_counts,
            encoder_offset,
            speed_filter_s,
            dc_link,
        };
        self.sensors_reach(&s, ranges, pole_pairs, ts)?;
        Ok(s)
    }

    /// The current ADC: phases, bits, gain, offset.
    fn current_adc(&self, x: &RawSensors) -> Result<(u32, u32, f64, f64)> {
        let phases = match x.current_phases {
            Some(v) => self.int(
                v,
                "sensors.current_phases",
                2,
                3,
                "a number of measured phases",
            )? as u32,
            None => 2,
        };
        let adc_bits = match x.current_adc_bits {
            Some(v) => self.int(
                v,
                "sensors.current_adc_bits",
                8,
                16,
                "an ADC word length in bits",
            )? as u32,
            None => 12,
        };
        let adc_max = ((1u64 << adc_bits) - 1) as f64;
        let a_per_count = self.num(
            x.current_a_per_count,
            "sensors.current_a_per_count",
            |g| g != 0.0 && g.abs() < 1e3,
            "A per ADC count, nonzero (negative for an inverting sensor), |gain| < 1000",
        )?;
        let offset_counts = self.opt_num(
            x.current_offset_counts,
            (1u64 << (adc_bits - 1)) as f64,
            "sensors.current_offset_counts",
            |o| o > 0.0 && o < adc_max,
            &format!("the count that reads 0 A, strictly between 0 and {adc_max}"),
        )?;
        Ok((phases, adc_bits, a_per_count, offset_counts))
    }

    /// The measured DC link, when `dc_link_v_per_count` is given (its other keys need it).
    fn dc_link_sensor(
        &self,
        x: &RawSensors,
        adc_bits: u32,
        vdc: f64,
    ) -> Result<Option<DcLinkSensor>> {
        let Some(g) = x.dc_link_v_per_count else {
            for (set, k) in [
                (x.dc_link_adc_bits.is_some(), "dc_link_adc_bits"),
                (x.dc_link_min_v.is_some(), "dc_link_min_v"),
            ] {
                if set {
                    return Err(self.err(
                        &format!("sensors.{k}"),
                        "a DC-link measurement needs `dc_link_v_per_count` (without it the DC link is inverter.dc_link_v)",
                    ));
                }
            }
            return Ok(None);
        };
        let v_per_count = self.num(
            g,
            "sensors.dc_link_v_per_count",
            |v| v > 0.0 && v < 1e3,
            "V per DC-link ADC count, > 0 and < 1000",
        )?;
        let bits = match x.dc_link_adc_bits {
            Some(v) => self.int(
                v,
                "sensors.dc_link_adc_bits",
                8,
                16,
                "an ADC word length in bits",
            )? as u32,
            None => adc_bits,
        };
        let max_v = v_per_count * ((1u64 << bits) - 1) as f64;
        if max_v < vdc {
            return Err(self.err(
                "sensors.dc_link_v_per_count",
                format!(
                    "the DC-link ADC reads at most {max_v:.4} V ({} counts of {v_per_count} V), below the nominal inverter.dc_link_v = {vdc} V; raise the gain",
                    (1u64 << bits) - 1
                ),
            ));
        }
        let min_v = self.opt_num(
            x.dc_link_min_v,
            0.5 * vdc,
            "sensors.dc_link_min_v",
            |v| v > 0.0 && v < vdc,
            &format!("the lowest bus voltage the controller works at, V, > 0 and below inverter.dc_link_v = {vdc}"),
        )?;
        if max_v / min_v > 64.0 {
            let at = if x.dc_link_min_v.is_some() {
                "sensors.dc_link_min_v"
            } else {
                "sensors.dc_link_v_per_count"
            };
            return Err(self.err_at(
                at,
                "sensors.dc_link_min_v",
                format!("the bus may range from {min_v} V to the ADC's {max_v:.1} V, more than 64:1; raise dc_link_min_v"),
            ));
        }
        Ok(Some(DcLinkSensor {
            v_per_count,
            adc_bits: bits,
            min_v,
            max_v,
        }))
    }

    /// The sensors read what the declared ranges reach: the ADC the largest phase current,
    /// the encoder the largest speed without ambiguity.
    fn sensors_reach(&self, s: &Sensors, ranges: &Ranges, pole_pairs: u32, ts: f64) -> Result<()> {
        let i_max = [ranges.id.lo, ranges.id.hi]
            .iter()
            .flat_map(|d| [ranges.iq.lo, ranges.iq.hi].map(|q| d.hypot(q)))
            .fold(0.0f64, f64::max);
        if s.full_scale_a() < i_max {
            return Err(self.err(
                "sensors.current_a_per_count",
                format!(
                    "the ADC reads at most {:.4} A ({} counts of {} A from the offset {}), less than the {:.4} A phase current the declared ranges reach (ranges.id_a, ranges.iq_a); raise the gain or narrow the ranges",
                    s.full_scale_a(),
                    s.offset_counts.min(s.adc_max() - s.offset_counts),
                    s.a_per_count.abs(),
                    s.offset_counts,
                    i_max
                ),
            ));
        }
        let w_max = ranges.omega.lo.abs().max(ranges.omega.hi.abs());
        let per_sample =
            w_max / pole_pairs as f64 * ts * s.encoder_counts as f64 / std::f64::consts::TAU;
        if per_sample >= s.encoder_counts as f64 / 4.0 {
            return Err(self.err(
                "sensors.encoder_counts",
                format!(
                    "at the largest declared speed the rotor moves {per_sample:.1} counts per sample, a quarter revolution or more: the speed from the count difference would be ambiguous (ranges.speed_rpm, sampling.period_s)"
                ),
            ));
        }
        Ok(())
    }
}
