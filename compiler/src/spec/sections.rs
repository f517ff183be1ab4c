//! The sections of the spec, one checking function each, and [`Cx::check`], which runs them
//! in the order their dependencies need and assembles the [`Spec`]: `[controller]`,
//! `[machine]`, `[sampling]`, `[inverter]`, `[ranges]`, `[torque_controller]`,
//! `[current_controller]`, `[budget]` and `[model]` here; `[tables]` in `tables.rs`;
//! `[target]`, `[hls]`, `[sensors]` and `[pwm]` in `hardware.rs`.

use super::load::Cx;
use super::prefix::prefix_problem;
use super::raw::*;
use super::*;
use crate::error::Result;
use std::f64::consts::PI;

/// `controller.emit`, with the index of each controller's item (for the cross-section checks).
pub(super) struct Emitted {
    pub(super) emit: Emit,
    pub(super) torque_item: Option<usize>,
    pub(super) current_item: Option<usize>,
}

/// `[inverter]`, checked.
struct Inverter {
    vdc: f64,
    limit: VoltageLimit,
    dead_time: f64,
    dead_time_band: f64,
}

impl Cx<'_> {
    /// Every section, checked and converted: the spec and the front ends' options.
    pub(super) fn check(&self, raw: RawSpec) -> Result<(Spec, IngestOptions)> {
        let (name, prefix, emitted) = self.controller(&raw.controller)?;
        // [machine] before [ranges]: the speed range needs the pole pairs.
        let (pole_pairs, resistance) = self.machine(&raw.machine)?;
        let (tables, mut options) = self.tables(&raw.tables)?;
        let (ts, delay_samples) = self.sampling(&raw.sampling)?;
        let inv = self.inverter(&raw.inverter, ts)?;
        let (ranges, grid_check) = self.ranges(&raw.ranges, pole_pairs)?;
        options.grid_check = grid_check;
        let torque_controller = self.torque_controller(raw.torque_controller.as_ref(), &ranges)?;
        self.emitted_section(
            emitted.torque_item,
            torque_controller.is_some(),
            "\"torque-ripple\" is emitted but the [torque_controller] section is missing; add it \
             (kp_a_per_nm, ki_a_per_nm_s, id_ref_a)",
        )?;
        let current_controller = self.current_controller(raw.current_controller.as_ref())?;
        self.emitted_section(
            emitted.current_item,
            current_controller.is_some(),
            "\"current\" is emitted but the [current_controller] section is missing; add it \
             (kp_d_v_per_a, kp_q_v_per_a, ki_d_v_per_a_s, ki_q_v_per_a_s)",
        )?;
        let target = self.target(&raw.target)?;
        let budget = self.budget(raw.budget.as_ref(), &ranges, inv.vdc)?;
        let model = self.model(raw.model.as_ref())?;
        let hls = match &raw.hls {
            Some(h) => Some(self.hls(h)?),
            None => None,
        };
        let pwm = match &raw.pwm {
            Some(p) => Some(self.pwm(p, &raw.inverter, emitted.emit)?),
            None => None,
        };
        let sensors = match &raw.sensors {
            Some(x) => Some(self.sensors(x, &ranges, pole_pairs, ts, inv.vdc)?),
            None => None,
        };
        let spec = Spec {
            path: self.path.to_path_buf(),
            name,
            prefix,
            emit: emitted.emit,
            tables,
            pole_pairs,
            resistance,
            ts,
            delay_samples,
            vdc: inv.vdc,
            limit: inv.limit,
            dead_time: inv.dead_time,
            dead_time_band: inv.dead_time_band,
            ranges,
            torque_controller,
            current_controller,
            target,
            budget,
            model,
            hls,
            sensors,
            pwm,
            spans: self.spans.clone(),
        };
        Ok((spec, options))
    }

    /// `[controller]`: the name, the symbol prefix and the controllers emitted.
    fn controller(&self, c: &RawController) -> Result<(String, String, Emitted)> {
        let name = self.nonempty_name(&c.name, "controller.name", "controller name")?;
        if let Some(problem) = prefix_problem(&c.prefix) {
            return Err(self.err("controller.prefix", problem));
        }
        let mut emit = Emit {
            torque_ripple: false,
            current: false,
            status: false,
        };
        let (mut torque_item, mut current_item, mut status_item) = (None, None, None);
        for (k, item) in c.emit.iter().enumerate() {
            let at = format!("controller.emit[{k}]");
            let slot = match item.as_str() {
                "torque-ripple" => (&mut emit.torque_ripple, &mut torque_item),
                "current" => (&mut emit.current, &mut current_item),
                "status" => (&mut emit.status, &mut status_item),
                other => {
                    return Err(self.err(
                        &at,
                        format!(
                            "unknown controller \"{other}\"; expected \"torque-ripple\" and/or \"current\" (and optionally \"status\")"
                        ),
                    ))
                }
            };
            if *slot.0 {
                return Err(self.err(&at, format!("\"{item}\" is listed twice")));
            }
            *slot.0 = true;
            *slot.1 = Some(k);
        }
        if !emit.torque_ripple && !emit.current {
            return Err(self.err(
                "controller.emit",
                "expected at least one controller: [\"torque-ripple\"], [\"current\"] or both",
            ));
        }
        let emitted = Emitted {
            emit,
            torque_item,
            current_item,
        };
        Ok((name, c.prefix.clone(), emitted))
    }

    /// A controller emitted (at item `item` of `controller.emit`) has its section.
    fn emitted_section(&self, item: Option<usize>, present: bool, missing: &str) -> Result<()> {
        match item {
            Some(k) if !present => Err(self.err(&format!("controller.emit[{k}]"), missing)),
            _ => Ok(()),
        }
    }

    /// `[machine]`: the pole pairs and the phase resistance.
    fn machine(&self, m: &RawMachine) -> Result<(u32, f64)> {
        let pp = m.pole_pairs;
        if !(1..=1000).contains(&pp) {
            return Err(self.err(
                "machine.pole_pairs",
                format!("expected an integer number of pole pairs from 1 to 1000, got {pp}"),
            ));
        }
        let resistance = self.num(
            m.resistance_ohm,
            "machine.resistance_ohm",
            |x| x >= 0.0,
            "a phase resistance >= 0 ohm",
        )?;
        Ok((pp as u32, resistance))
    }

    /// `[sampling]`: the period and the delay before a voltage applies.
    fn sampling(&self, s: &RawSampling) -> Result<(f64, u32)> {
        let ts = self.num(
            s.period_s,
            "sampling.period_s",
            |x| x > 0.0 && x < 1.0,
            "a sampling period in seconds, > 0 and < 1 (e.g. 50e-6)",
        )?;
        let delay_samples = match s.delay_samples {
            None => 0,
            Some(d @ (0 | 1)) => d as u32,
            Some(d) => {
                return Err(self.err(
                    "sampling.delay_samples",
                    format!(
                        "expected 0 (the voltage applies at the sample it is computed from) or 1 (from the next sample, as on an MCU that computes during the period), got {d}"
                    ),
                ))
            }
        };
        Ok((ts, delay_samples))
    }

    /// `[inverter]`: the DC link, the voltage limit and the dead time.
    fn inverter(&self, i: &RawInverter, ts: f64) -> Result<Inverter> {
        let vdc = self.num(
            i.dc_link_v,
            "inverter.dc_link_v",
            |x| x > 0.0,
            "a DC-link voltage > 0 V",
        )?;
        let limit = self.choice(
            i.limit.as_ref(),
            "inverter.limit",
            &[("circle", VoltageLimit::Circle)],
            VoltageLimit::Circle,
        )?;
        let dead_time = self.opt_num(
            i.dead_time_s,
            0.0,
            "inverter.dead_time_s",
            |x| (0.0..0.25 * ts).contains(&x),
            "a dead time >= 0 s, under a quarter of sampling.period_s",
        )?;
        let dead_time_band = self.opt_num(
            i.dead_time_band_a,
            DEFAULT_DEAD_TIME_BAND_A,
            "inverter.dead_time_band_a",
            |x| x > 0.0,
            "a current band > 0 A",
        )?;
        Ok(Inverter {
            vdc,
            limit,
            dead_time,
            dead_time_band,
        })
    }

    /// `[ranges]` in SI (the speed in electrical rad/s), and `ranges.grid_check`.
    fn ranges(&self, r: &RawRanges, pole_pairs: u32) -> Result<(Ranges, GridCheck)> {
        let id = self.range(&r.id_a, "ranges.id_a", "A")?;
        let iq = self.range(&r.iq_a, "ranges.iq_a", "A")?;
        let rpm = self.range(&r.speed_rpm, "ranges.speed_rpm", "mechanical rpm")?;
        let torque = self.range(&r.torque_nm, "ranges.torque_nm", "Nm")?;
        let grid_check = self.choice(
            r.grid_check.as_ref(),
            "ranges.grid_check",
            &[("error", GridCheck::Error), ("warn", GridCheck::Warn)],
            GridCheck::Error,
        )?;
        let step = |v: Option<f64>, key: &str, what: &str| match v {
            Some(x) => self.num(x, key, |x| x > 0.0, what).map(Some),
            None => Ok(None),
        };
        let rpm_to_el = pole_pairs as f64 * 2.0 * PI / 60.0;
        let ranges = Ranges {
            id,
            iq,
            omega: Range {
                lo: rpm.lo * rpm_to_el,
                hi: rpm.hi * rpm_to_el,
            },
            torque,
            current_step: step(
                r.current_step_a,
                "ranges.current_step_a",
                "a current change per sample in A, > 0",
            )?,
            torque_step: step(
                r.torque_step_nm,
                "ranges.torque_step_nm",
                "a torque-command change per sample in Nm, > 0",
            )?,
        };
        Ok((ranges, grid_check))
    }

    /// `[torque_controller]`: gains >= 0, the d-axis command inside `ranges.id_a`.
    fn torque_controller(
        &self,
        tc: Option<&RawTorque>,
        ranges: &Ranges,
    ) -> Result<Option<TorqueController>> {
        let Some(tc) = tc else { return Ok(None) };
        let kp = self.num(
            tc.kp_a_per_nm,
            "torque_controller.kp_a_per_nm",
            |x| x >= 0.0,
            "a gain >= 0 A/Nm",
        )?;
        let ki = self.num(
            tc.ki_a_per_nm_s,
            "torque_controller.ki_a_per_nm_s",
            |x| x >= 0.0,
            "a gain >= 0 A/(Nm s)",
        )?;
        let reference = self.current_reference(tc, ranges)?;
        let id = ranges.id;
        let id_ref = match tc.id_ref_a {
            _ if reference != CurrentReference::Constant => 0.0,
            Some(x) => self.num(
                x,
                "torque_controller.id_ref_a",
                |x| x >= id.lo && x <= id.hi,
                &format!(
                    "a d-axis current inside ranges.id_a = [{}, {}] A",
                    id.lo, id.hi
                ),
            )?,
            None if id.lo <= 0.0 && 0.0 <= id.hi => 0.0,
            None => {
                return Err(self.err(
                    "ranges.id_a",
                    format!(
                        "the default torque_controller.id_ref_a = 0 A is outside [{}, {}] A; \
                         set id_ref_a or widen the range",
                        id.lo, id.hi
                    ),
                ))
            }
        };
        Ok(Some(TorqueController {
            kp,
            ki,
            id_ref,
            reference,
            inversion: tc.inversion.unwrap_or(true),
        }))
    }

    /// `torque_controller.current_reference` and the keys of `"mtpa"`.
    fn current_reference(&self, tc: &RawTorque, ranges: &Ranges) -> Result<CurrentReference> {
        let mtpa = self.choice(
            tc.current_reference.as_ref(),
            "torque_controller.current_reference",
            &[("constant", false), ("mtpa", true)],
            false,
        )?;
        if !mtpa {
            let only = "applies to current_reference = \"mtpa\" only (the constant reference \
                        is id_ref_a): remove it or set current_reference = \"mtpa\"";
            for (v, key) in [
                (tc.current_max_a, "current_max_a"),
                (tc.voltage_margin_pct, "voltage_margin_pct"),
            ] {
                if v.is_some() {
                    return Err(
                        self.err(&format!("torque_controller.{key}"), format!("{key} {only}"))
                    );
                }
            }
            return Ok(CurrentReference::Constant);
        }
        if tc.id_ref_a.is_some() {
            return Err(self.err(
                "torque_controller.id_ref_a",
                "with current_reference = \"mtpa\" the d-axis current comes from the behavior \
                 model; id_ref_a is the constant reference's: remove it",
            ));
        }
        let reach = (-ranges.id.lo).min(ranges.iq.hi);
        let current_max = match tc.current_max_a {
            Some(x) => self.num(
                x,
                "torque_controller.current_max_a",
                |x| x > 0.0 && x <= reach,
                &format!(
                    "a current magnitude > 0 A within the declared ranges (at most \
                     min(-ranges.id_a lo, ranges.iq_a hi) = {reach} A)"
                ),
            )?,
            None if reach > 0.0 => reach,
            None => {
                return Err(self.err(
                    "torque_controller.current_reference",
                    format!(
                        "the minimum-current reference needs negative d-axis and positive q-axis \
                         currents, but ranges.id_a starts at {} A and ranges.iq_a ends at {} A; \
                         widen the ranges",
                        ranges.id.lo, ranges.iq.hi
                    ),
                ))
            }
        };
        let voltage_margin = self.opt_num(
            tc.voltage_margin_pct,
            5.0,
            "torque_controller.voltage_margin_pct",
            |x| (0.0..50.0).contains(&x),
            "a share of the voltage limit from 0 to under 50 %",
        )? / 100.0;
        Ok(CurrentReference::Mtpa(Mtpa {
            current_max,
            voltage_margin,
        }))
    }

    /// `[current_controller]`: the feed-forward, the compensation, the model's voltage and
    /// tracking, gains >= 0.
    fn current_controller(&self, cc: Option<&RawCurrent>) -> Result<Option<CurrentController>> {
        let Some(cc) = cc else { return Ok(None) };
        let gain = |x: f64, key: &str, unit: &str| {
            self.num(
                x,
                &format!("current_controller.{key}"),
                |x| x >= 0.0,
                &format!("a gain >= 0 {unit}"),
            )
        };
        Ok(Some(CurrentController {
            feedforward: self.choice(
                cc.feedforward.as_ref(),
                "current_controller.feedforward",
                &[
                    ("flux-map", FeedForward::FluxMap),
                    ("inductance", FeedForward::Inductance),
                ],
                FeedForward::FluxMap,
            )?,
            compensation: cc.compensation.unwrap_or(true),
            model_voltage: self.choice(
                cc.model_voltage.as_ref(),
                "current_controller.model_voltage",
                &[
                    ("model-based", ModelVoltage::ModelBased),
                    ("applied", ModelVoltage::Applied),
                ],
                ModelVoltage::ModelBased,
            )?,
            model_tracking: self.opt_num(
                cc.model_tracking,
                0.0,
                "current_controller.model_tracking",
                |x| (0.0..=1.0).contains(&x),
                "a fraction of the model's error per sample, 0 to 1",
            )?,
            voltage_limit: self.choice(
                cc.voltage_limit.as_ref(),
                "current_controller.voltage_limit",
                &[
                    ("radial", LimitPriority::Radial),
                    ("d-axis-first", LimitPriority::DAxisFirst),
                ],
                LimitPriority::Radial,
            )?,
            kp_d: gain(cc.kp_d_v_per_a, "kp_d_v_per_a", "V/A")?,
            kp_q: gain(cc.kp_q_v_per_a, "kp_q_v_per_a", "V/A")?,
            ki_d: gain(cc.ki_d_v_per_a_s, "ki_d_v_per_a_s", "V/(A s)")?,
            ki_q: gain(cc.ki_q_v_per_a_s, "ki_q_v_per_a_s", "V/(A s)")?,
        }))
    }

    /// `[budget]`: each key > 0; the defaults scale with the declared ranges and the DC link.
    fn budget(&self, raw: Option<&RawBudget>, ranges: &Ranges, vdc: f64) -> Result<Budget> {
        let imax = ranges
            .id
            .lo
            .abs()
            .max(ranges.id.hi.abs())
            .max(ranges.iq.lo.abs())
            .max(ranges.iq.hi.abs());
        let tmax = ranges.torque.lo.abs().max(ranges.torque.hi.abs());
        let d = Budget::defaults(vdc / 3f64.sqrt(), imax, tmax);
        let Some(b) = raw else { return Ok(d) };
        let pos = |x: f64| x > 0.0;
        Ok(Budget {
            voltage_v: self.opt_num(
                b.voltage_v,
                d.voltage_v,
                "budget.voltage_v",
                pos,
                "a voltage error in V, > 0",
            )?,
            torque_nm: self.opt_num(
                b.torque_nm,
                d.torque_nm,
                "budget.torque_nm",
                pos,
                "a torque error in Nm, > 0",
            )?,
            current_a: self.opt_num(
                b.current_a,
                d.current_a,
                "budget.current_a",
                pos,
                "a current error in A, > 0",
            )?,
            model_current_a: self.opt_num(
                b.model_current_a,
                d.model_current_a,
                "budget.model_current_a",
                pos,
                "a current error in A per step, > 0",
            )?,
            tables_percent: self.opt_num(
                b.tables_percent,
                d.tables_percent,
                "budget.tables_percent",
                |x| x > 0.0 && x < 100.0,
                "a percentage of each table's largest |value|, > 0 and < 100",
            )?,
        })
    }

    /// `[model]`.
    fn model(&self, raw: Option<&RawModel>) -> Result<ModelOptions> {
        let d = ModelOptions::default();
        let Some(m) = raw else { return Ok(d) };
        Ok(ModelOptions {
            fit_tolerance_percent: self.opt_num(
                m.fit_tolerance_percent,
                d.fit_tolerance_percent,
                "model.fit_tolerance_percent",
                |x| (0.0..100.0).contains(&x),
                "a percentage of each quantity's largest |value|, >= 0 and < 100",
            )?,
        })
    }
}
