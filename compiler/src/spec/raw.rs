//! The spec as TOML gives it: serde structs, one per section, with every key the loader
//! knows (`deny_unknown_fields`: any other key is an error). Plain values: where each key is
//! written comes from [`super::spans`], by its dotted path.

use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSpec {
    pub(super) controller: RawController,
    pub(super) tables: RawTables,
    pub(super) machine: RawMachine,
    pub(super) sampling: RawSampling,
    pub(super) inverter: RawInverter,
    pub(super) ranges: RawRanges,
    pub(super) torque_controller: Option<RawTorque>,
    pub(super) current_controller: Option<RawCurrent>,
    pub(super) target: RawTarget,
    pub(super) budget: Option<RawBudget>,
    pub(super) model: Option<RawModel>,
    pub(super) hls: Option<RawHls>,
    pub(super) sensors: Option<RawSensors>,
    pub(super) pwm: Option<RawPwm>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSensors {
    pub(super) current_phases: Option<i64>,
    pub(super) current_adc_bits: Option<i64>,
    pub(super) current_a_per_count: f64,
    pub(super) current_offset_counts: Option<f64>,
    pub(super) encoder_counts: i64,
    pub(super) encoder_offset_counts: Option<i64>,
    pub(super) speed_filter_s: f64,
    pub(super) dc_link_v_per_count: Option<f64>,
    pub(super) dc_link_adc_bits: Option<i64>,
    pub(super) dc_link_min_v: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPwm {
    pub(super) timer_top: i64,
    pub(super) alignment: Option<String>,
    pub(super) modulation: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawHls {
    pub(super) part: Option<String>,
    pub(super) clock_mhz: Option<f64>,
    pub(super) setting: Option<String>,
    pub(super) ii: Option<i64>,
    pub(super) multipliers_max: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBudget {
    pub(super) voltage_v: Option<f64>,
    pub(super) torque_nm: Option<f64>,
    pub(super) current_a: Option<f64>,
    pub(super) model_current_a: Option<f64>,
    pub(super) tables_percent: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub(super) fit_tolerance_percent: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawController {
    pub(super) name: String,
    pub(super) prefix: String,
    pub(super) emit: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTables {
    pub(super) file: String,
    pub(super) format: Option<String>,
    pub(super) point_column: Option<String>,
    pub(super) snap_tolerance_a: Option<f64>,
    pub(super) snap_tolerance_deg: Option<f64>,
    pub(super) duplicates: Option<String>,
    pub(super) periodicity_tolerance: Option<f64>,
    pub(super) form: Option<String>,
    pub(super) beta: Option<String>,
    pub(super) resample: Option<RawResample>,
    pub(super) positions: Option<String>,
    pub(super) repair: Option<String>,
    pub(super) torque_tolerance_pct: Option<f64>,
    pub(super) flux_range_vs: Option<Vec<f64>>,
    pub(super) dims: Option<Vec<String>>,
    pub(super) columns: Option<RawColumns>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawResample {
    pub(super) id_a: Vec<f64>,
    pub(super) iq_a: Vec<f64>,
    pub(super) nodes: Vec<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawColumns {
    pub(super) id: Option<RawColumn>,
    pub(super) iq: Option<RawColumn>,
    pub(super) i: Option<RawColumn>,
    pub(super) beta: Option<RawColumn>,
    pub(super) theta: Option<RawThetaColumn>,
    pub(super) psi_d: Option<RawColumn>,
    pub(super) psi_q: Option<RawColumn>,
    pub(super) ld: Option<RawColumn>,
    pub(super) lq: Option<RawColumn>,
    pub(super) psi_m: Option<RawColumn>,
    pub(super) torque: Option<RawColumn>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawColumn {
    pub(super) name: String,
    pub(super) unit: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawThetaColumn {
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) frame: Option<String>,
    pub(super) offset_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMachine {
    pub(super) pole_pairs: i64,
    pub(super) resistance_ohm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSampling {
    pub(super) period_s: f64,
    pub(super) delay_samples: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInverter {
    pub(super) dc_link_v: f64,
    pub(super) limit: Option<String>,
    pub(super) dead_time_s: Option<f64>,
    pub(super) dead_time_band_a: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRanges {
    pub(super) id_a: Vec<f64>,
    pub(super) iq_a: Vec<f64>,
    pub(super) speed_rpm: Vec<f64>,
    pub(super) torque_nm: Vec<f64>,
    pub(super) current_step_a: Option<f64>,
    pub(super) torque_step_nm: Option<f64>,
    pub(super) grid_check: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTorque {
    pub(super) kp_a_per_nm: f64,
    pub(super) ki_a_per_nm_s: f64,
    pub(super) id_ref_a: Option<f64>,
    pub(super) inversion: Option<bool>,
    pub(super) current_reference: Option<String>,
    pub(super) current_max_a: Option<f64>,
    pub(super) voltage_margin_pct: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCurrent {
    pub(super) feedforward: Option<String>,
    pub(super) compensation: Option<bool>,
    pub(super) model_voltage: Option<String>,
    pub(super) model_tracking: Option<f64>,
    pub(super) voltage_limit: Option<String>,
    pub(super) kp_d_v_per_a: f64,
    pub(super) kp_q_v_per_a: f64,
    pub(super) ki_d_v_per_a_s: f64,
    pub(super) ki_q_v_per_a_s: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTarget {
    pub(super) profile: Option<String>,
    pub(super) word_bits: Option<i64>,
    pub(super) table_bits: Option<i64>,
    pub(super) mul_64: Option<bool>,
    pub(super) hardware_divide: Option<bool>,
    pub(super) fpu: Option<bool>,
    pub(super) optimize: Option<String>,
    pub(super) table_bytes_max: Option<i64>,
    pub(super) tables: Option<String>,
}
