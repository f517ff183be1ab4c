//! The controller spec (`pmsmc.toml`): its validated, unit-converted form.
//!
//! Owns: parsing the TOML (`toml_edit`, which keeps spans), the map from every key to its line
//! and column ([`Spans`], kept in the [`Spec`] for the later stages' messages), checking every
//! key (unknown, missing, wrong type, impossible value) with the line and column of the
//! offending key, resolving paths relative to the spec file, converting units (rpm to
//! electrical rad/s, deg to rad), resolving the target profile, and the checks of the spec
//! against the behavior model (`gains.rs`: unstable gains; `reach.rs`: a torque range beyond
//! the map). Must not: read the tables (that is `ingest`), or know about the IR.
//!
//! Layout: `load.rs` (the entry points, the checking context and its value checks),
//! `sections.rs`, `tables.rs` and `hardware.rs` (one function per section), `raw.rs` (the serde
//! structs), `spans.rs`, `depth.rs` (the nesting guard that runs before the parser),
//! `prefix.rs` (the symbol prefix), `target.rs` (the profiles).
//!
//! The TOML layout is documented in `docs/spec.md`; `examples/pm270l8/pmsmc.toml` is a
//! complete example.

use crate::error::{Diagnostic, Note};
use std::path::PathBuf;

mod depth;
mod gains;
mod hardware;
mod load;
mod magnitudes;
mod prefix;
mod raw;
mod reach;
mod sections;
mod spans;
mod tables;
mod target;

pub use crate::model::ModelOptions;
pub use gains::check as check_gains;
pub use load::{load, load_all, parse, parse_all, MAX_SPEC_BYTES};
pub use magnitudes::check as check_magnitudes;
pub use reach::torque_reach;
pub use spans::{Pos, Spans};
pub use target::{profile as target_profile, profile_names as target_profile_names, Profile};

/// Which controllers the step function contains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Emit {
    pub torque_ripple: bool,
    pub current: bool,
    /// The `status` output: a bit per clamped input, set when the input was outside its
    /// declared range (`"status"` in `controller.emit`).
    pub status: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableFormat {
    Csv,
    /// A FEMAG result file (`.BATCH`, `.BCH`): phase currents, flux linkages and torque per
    /// rotor position, transformed to dq by the front end.
    Femag,
    /// A MATLAB .mat (level 5) file of numeric arrays.
    Mat,
    /// A JSON object of numeric arrays.
    Json,
}

/// What to do when an operating point appears more than once in the tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DuplicateRule {
    /// Keep the first occurrence in file order.
    First,
    /// Keep the last occurrence in file order.
    Last,
    /// Average the occurrences, position by position.
    Mean,
    /// Average them when every quantity agrees within [`DUPLICATE_AGREEMENT_PCT`] of its
    /// largest |value| (a solver that computes one point twice), refuse them otherwise. The
    /// default for FEMAG result files, whose psid-q runs compute the no-load point first and
    /// again in the grid.
    Agreeing,
    /// Refuse the file.
    Error,
}

/// How close (percent of each quantity's largest |value|) repeated operating points must be
/// for `tables.duplicates = "agreeing"` to average them.
pub const DUPLICATE_AGREEMENT_PCT: f64 = 0.5;

/// The frame the angle column is given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AngleFrame {
    Electrical,
    /// Multiplied by the pole pairs.
    Mechanical,
}

/// One mapped column: its header name and the factor to SI (A, Vs, Nm, rad).
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    /// The unit as written in the spec (`"A"`, `"mVs"`, `"deg"`...).
    pub unit: String,
    /// Multiply the file's value by this to get SI.
    pub to_si: f64,
    /// Line of this column's entry in the spec, for errors about it.
    pub spec_line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Columns {
    pub id: Column,
    pub iq: Column,
    /// `None`: a 2-D map without rotor position.
    pub theta: Option<Column>,
    pub theta_frame: AngleFrame,
    /// Electrical angle added to every angle after the frame conversion, rad.
    pub theta_offset: f64,
    pub psi_d: Column,
    pub psi_q: Column,
    pub torque: Option<Column>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TableSource {
    /// Resolved path (relative paths are relative to the spec's folder).
    pub file: PathBuf,
    pub format: TableFormat,
    pub point_column: Option<String>,
    pub columns: Columns,
    /// Current jitter snapped to the grid, A.
    pub snap_current: f64,
    /// Angle jitter snapped to the grid, electrical rad.
    pub snap_angle: f64,
    pub duplicates: DuplicateRule,
    /// Allowed mismatch of a repeated period-end position, relative to the table's max |value|.
    pub periodicity_tolerance: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoltageLimit {
    /// |v| <= Vdc / sqrt(3), direction kept.
    Circle,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeedForward {
    /// Exact inverse of the flux-map model: R i* + dpsi/di di*/dt + w (dpsi/dtheta + J psi).
    FluxMap,
    /// Apparent Ld, Lq and Psi.
    Inductance,
}

/// The voltage the behavior model is advanced with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelVoltage {
    /// The applied voltage less the PI's share of it: `s (v_ff + v_comp)` (the default).
    ModelBased,
    /// The whole applied voltage, PI included (the compensation then cancels the PI one
    /// sample later; kept to show why the default differs).
    Applied,
}

/// A closed interval in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranges {
    pub id: Range,
    pub iq: Range,
    /// Electrical angular speed, rad/s (from `speed_rpm`, mechanical).
    pub omega: Range,
    pub torque: Range,
    /// The largest change of a current command from one sample to the next, A (commands
    /// are rate-limited to it). `None`: the largest step the inverter can make in one
    /// sample at the machine's smallest incremental inductance, `Vmax Ts / L_min`.
    pub current_step: Option<f64>,
    /// The largest change of the torque command the torque controller takes from one sample
    /// to the next, Nm (a slew limit: a step command becomes a ramp the inverter can follow).
    /// `None`: the command is taken as it comes.
    pub torque_step: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueController {
    /// A/Nm
    pub kp: f64,
    /// A/(Nm s)
    pub ki: f64,
    /// The d-axis current command with `current_reference = "constant"`, A (0 with
    /// `"mtpa"`, where it is not used).
    pub id_ref: f64,
    /// How the d-axis current is chosen (`torque_controller.current_reference`).
    pub reference: CurrentReference,
    /// Torque-inversion feed-forward (`torque_controller.inversion`): the q-axis current the
    /// model says gives the commanded torque at the angle the command is due, with the PI
    /// correcting what remains.
    pub inversion: bool,
}

/// How the torque controller chooses the d-axis current (`torque_controller.current_reference`,
/// docs/controllers.md, "The current reference").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CurrentReference {
    /// `id* = torque_controller.id_ref_a`, a constant.
    Constant,
    /// From the behavior model at compile time: the least current for the commanded mean
    /// torque (MTPA); where the speed and the DC link leave too little voltage for it, the
    /// current on the constant-torque curve whose voltage stays within the limit less the
    /// margin (field weakening); past the maximum torque per voltage, the torque saturates.
    Mtpa(Mtpa),
}

/// The limits of the `"mtpa"` reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mtpa {
    /// The largest current magnitude the reference uses, A (`torque_controller.current_max_a`).
    pub current_max: f64,
    /// The share of the modulator's steady-state voltage limit kept free for the current
    /// controller (`torque_controller.voltage_margin_pct` / 100).
    pub voltage_margin: f64,
}

impl TorqueController {
    /// The limits of the `"mtpa"` reference, if it is chosen.
    pub fn mtpa(&self) -> Option<Mtpa> {
        match self.reference {
            CurrentReference::Mtpa(m) => Some(m),
            CurrentReference::Constant => None,
        }
    }
}

/// How the current controller limits its voltage command (docs/controllers.md, "The
/// voltage limit").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitPriority {
    /// The command scaled onto the limit, its direction kept.
    Radial,
    /// The d axis first: `vd` within [`D_FIRST_SHARE`] of the limit, `vq` within what is
    /// left, `sqrt(limit^2 - vd^2)`; the torque PI holds while the voltage is limited.
    /// Field weakening keeps control of the flux this way.
    DAxisFirst,
}

/// With [`LimitPriority::DAxisFirst`], the largest share of the limit the d axis takes.
pub const D_FIRST_SHARE: f64 = 0.9;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurrentController {
    pub feedforward: FeedForward,
    pub compensation: bool,
    /// What drives the behavior model (docs/controllers.md, step 4).
    pub model_voltage: ModelVoltage,
    /// While the voltage is limited, the share of the model's error against the measured
    /// current that the model takes back per sample (`current_controller.model_tracking`,
    /// 0 to 1; 0: the model never looks at the measurement).
    pub model_tracking: f64,
    /// How the voltage is limited (`current_controller.voltage_limit`).
    pub voltage_limit: LimitPriority,
    /// V/A
    pub kp_d: f64,
    pub kp_q: f64,
    /// V/(A s)
    pub ki_d: f64,
    pub ki_q: f64,
}

/// The numeric target: from a profile in `targets/`, or from `word_bits` alone.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// Profile name, or `"generic"`.
    pub name: String,
    /// Signal word length: 16 or 32.
    pub word_bits: u32,
    /// Table value storage: 8, 16 or 32 (at most `word_bits`).
    pub table_bits: u32,
    /// The CPU has a 32x32 -> 64 multiply instruction.
    pub mul_64: bool,
    pub hardware_divide: bool,
    pub fpu: bool,
    /// What the table representations optimize (`target.optimize`).
    pub optimize: Optimize,
    /// A limit on the bytes of all tables (`target.table_bytes_max`).
    pub table_bytes_max: Option<usize>,
    /// The table forms allowed (`target.tables`).
    pub tables: TableForms,
}

impl Target {
    /// This target with the word length and instruction set of profile `name` (the table,
    /// optimization and byte settings kept).
    pub fn with_profile(&self, name: &str) -> crate::error::Result<Target> {
        let p = target_profile(name)?.ok_or_else(|| {
            crate::error::Diagnostic::input(format!("no target profile `{name}`"))
        })?;
        Ok(Target {
            name: p.name,
            word_bits: p.word_bits,
            table_bits: self.table_bits.min(p.word_bits),
            mul_64: p.mul_64,
            hardware_divide: p.hardware_divide,
            fpu: p.fpu,
            ..self.clone()
        })
    }
}

/// The table forms `compress` may choose from (`target.tables`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableForms {
    /// Every form: Fourier series in the angle, grids over one period, coarser current
    /// grids, 8 to `table_bits` bits.
    Auto,
    /// The FEA's own grid in current and angle, no change of basis, the narrowest of 8, 16,
    /// 32 bits (up to `table_bits`) that meets the table budget: what a lookup-table word
    /// length optimizer gives (a baseline).
    Grid,
    /// The FEA's own grid at exactly `table_bits` (with 32, the uncompressed tables).
    Raw,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Optimize {
    /// The fewest table bytes that meet the table budget.
    Size,
    /// The fewest instructions per step, within `table_bytes_max` if given.
    Speed,
}

/// The error budget (`[budget]`): the fixed-point arithmetic's largest error against the
/// same model in exact arithmetic, one step, worst case over the declared ranges; and the
/// tables' representation error against the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// vd, vq and the current PI integrators, V.
    pub voltage_v: f64,
    /// The torque estimate, Nm.
    pub torque_nm: f64,
    /// The current commands and the torque PI integrator, A.
    pub current_a: f64,
    /// The behavior-model current after one step, A.
    pub model_current_a: f64,
    /// Each table against the model, a percentage of the quantity's largest |value| at the
    /// FEA nodes and samples (`budget.tables_percent`).
    pub tables_percent: f64,
}

/// `budget.tables_percent` when not given, %; also the table budget of
/// [`crate::compress::Options::default`].
pub const DEFAULT_TABLES_PERCENT: f64 = 0.5;

impl Budget {
    /// The defaults, from the voltage limit and the largest declared current and torque:
    /// 0.1 % of Vmax, 0.01 % of the torque range, 0.02 % and 0.04 % of the current range,
    /// tables within 0.5 %.
    pub fn defaults(vmax: f64, imax: f64, tmax: f64) -> Budget {
        Budget {
            voltage_v: 1e-3 * vmax,
            torque_nm: 1e-4 * tmax,
            current_a: 2e-4 * imax,
            model_current_a: 4e-4 * imax,
            tables_percent: DEFAULT_TABLES_PERCENT,
        }
    }
}

/// The validated spec, in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// The spec file as given.
    pub path: PathBuf,
    pub name: String,
    /// A C identifier prefix, also the Rust module name.
    pub prefix: String,
    pub emit: Emit,
    pub tables: TableSource,
    pub pole_pairs: u32,
    /// Phase resistance, ohm.
    pub resistance: f64,
    /// Sampling period, s.
    pub ts: f64,
    /// Samples between the measurement a voltage is computed from and the instant it applies
    /// (`sampling.delay_samples`, 0 or 1): 1 on an MCU that computes during the period and
    /// updates the PWM at the next sample.
    pub delay_samples: u32,
    /// DC-link voltage, V.
    pub vdc: f64,
    pub limit: VoltageLimit,
    /// The inverter's dead time, s (`inverter.dead_time_s`; 0: no dead-time compensation).
    /// The current controller adds the mean voltage it loses per phase, `Vdc td / Ts`, with
    /// the sign of the commanded phase current.
    pub dead_time: f64,
    /// The current band over which the compensation's sign ramps linearly, A
    /// (`inverter.dead_time_band_a`, default 2 A).
    pub dead_time_band: f64,
    pub ranges: Ranges,
    pub torque_controller: Option<TorqueController>,
    pub current_controller: Option<CurrentController>,
    pub target: Target,
    pub budget: Budget,
    /// `[model]`: how the behavior model is fitted to the FEA samples.
    pub model: ModelOptions,
    /// `[hls]`: the FPGA target of `pmsmc compile --target hls`; `None` without the section
    /// (the HLS back end then uses [`Hls::default`]).
    pub hls: Option<Hls>,
    /// `[sensors]`: the step takes ADC and encoder counts instead of dq currents, angle and
    /// speed; `None`: the dq interface.
    pub sensors: Option<Sensors>,
    /// `[pwm]`: the step returns the timer's three compare values, and the voltage limit is
    /// the modulator's; `None`: dq voltages only, limited by `inverter.limit`.
    pub pwm: Option<Pwm>,
    /// Where each key is in the spec file (empty for a spec built in code), for the messages
    /// of the later stages: [`Spec::diagnostic`], [`Spec::locate`].
    pub spans: Spans,
}

/// `[sensors]`, validated: phase-current ADCs and an incremental encoder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensors {
    /// Phases with a current ADC: 2 (a, b; c = -a - b) or 3.
    pub phases: u32,
    /// ADC word length: counts run 0 ..= 2^bits - 1.
    pub adc_bits: u32,
    /// A per count (the sign of the current sensor included).
    pub a_per_count: f64,
    /// The count that reads 0 A.
    pub offset_counts: f64,
    /// Encoder counts per mechanical revolution.
    pub encoder_counts: u32,
    /// The count at which the electrical angle (the tables' frame) is 0.
    pub encoder_offset: u32,
    /// Time constant of the first-order low-pass on the speed from the encoder's count
    /// difference, s (0: no filter).
    pub speed_filter_s: f64,
    /// A measured DC link: the input `vdc_counts` read as `counts * v_per_count`, clamped to
    /// `[min_v, max_v]`; `None`: the DC link is `inverter.dc_link_v`.
    pub dc_link: Option<DcLinkSensor>,
}

/// The DC-link voltage measurement of `[sensors]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DcLinkSensor {
    /// V per count.
    pub v_per_count: f64,
    /// ADC word length.
    pub adc_bits: u32,
    /// The lowest bus voltage the controller works at (readings below are clamped to it
    /// and flagged), V.
    pub min_v: f64,
    /// The ADC's full-scale reading, V.
    pub max_v: f64,
}

impl Sensors {
    /// The largest count of the current ADC.
    pub fn adc_max(&self) -> f64 {
        ((1u64 << self.adc_bits) - 1) as f64
    }
    /// The largest phase current the ADC reads without saturating, A (either sign).
    pub fn full_scale_a(&self) -> f64 {
        self.a_per_count.abs() * self.offset_counts.min(self.adc_max() - self.offset_counts)
    }
}

/// Timer counting for `[pwm]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alignment {
    /// Up-down counting between 0 and `timer_top`: a compare value of `timer_top` is 100 %.
    Center,
    /// Up counting from 0 to `timer_top`: a period of `timer_top + 1` counts, a compare
    /// value of `timer_top + 1` is 100 %.
    Edge,
}

/// The modulation of `[pwm]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Modulation {
    /// Space vector (min-max zero sequence): the hexagon, |phase-voltage span| <= Vdc.
    Svm,
    /// Sine: the circle |v| <= Vdc / 2.
    Sine,
}

/// `[pwm]`, validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pwm {
    /// The timer's auto-reload value.
    pub timer_top: u32,
    pub alignment: Alignment,
    pub modulation: Modulation,
}

impl Pwm {
    /// The compare value of 100 % duty.
    pub fn full(&self) -> f64 {
        match self.alignment {
            Alignment::Center => self.timer_top as f64,
            Alignment::Edge => self.timer_top as f64 + 1.0,
        }
    }
}

/// The part `[hls]` assumes when `part` is not given: a Zynq UltraScale+ (DSP48E2 slices,
/// BRAM18), the device of the ZCU104 board.
pub const HLS_DEFAULT_PART: &str = "xczu7ev-ffvc1156-2-e";

/// `hls.multipliers_max` of the area setting when not given.
pub const HLS_DEFAULT_MULTIPLIERS: u32 = 4;

/// What the HLS schedule optimizes (`hls.setting`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HlsSetting {
    /// `PIPELINE II=ii` (1 by default): a new sample every `ii` clocks, every product on its
    /// own multiplier (multi-axis or hardware-in-the-loop use).
    Throughput,
    /// Few multipliers shared through `ALLOCATION` (`multipliers_max`), pipelined only when
    /// `ii` is given: one control loop with thousands of clocks per sample.
    Area,
}

/// `[hls]`, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Hls {
    /// The FPGA part of `run_hls.tcl` (`set_part`).
    pub part: String,
    /// The target clock, MHz (`create_clock -period`).
    pub clock_mhz: f64,
    pub setting: HlsSetting,
    /// The pipeline's initiation interval in clocks; `None`: the step is not pipelined.
    pub ii: Option<u32>,
    /// The `ALLOCATION` limit on multiplier instances (area only).
    pub multipliers_max: Option<u32>,
}

impl Default for Hls {
    /// The throughput setting at 100 MHz on [`HLS_DEFAULT_PART`].
    fn default() -> Self {
        Hls {
            part: HLS_DEFAULT_PART.to_string(),
            clock_mhz: 100.0,
            setting: HlsSetting::Throughput,
            ii: Some(1),
            multipliers_max: None,
        }
    }
}

impl Hls {
    /// The area setting with `multipliers` shared multipliers, not pipelined, at 100 MHz.
    pub fn area(multipliers: u32) -> Self {
        Hls {
            setting: HlsSetting::Area,
            ii: None,
            multipliers_max: Some(multipliers),
            ..Hls::default()
        }
    }
}

/// How the current axes are given.
#[derive(Clone, Debug, PartialEq)]
pub enum Currents {
    /// `id` and `iq` columns on a uniform grid.
    Dq { id: Column, iq: Column },
    /// Current amplitude `i` and phase `beta` on a uniform (I, beta) grid, resampled onto a
    /// uniform (id, iq) grid ([`IngestOptions::polar`] says how).
    Polar { i: Column, beta: Column },
}

/// Where the current phase angle beta is measured from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BetaConvention {
    /// id = -I sin(beta), iq = I cos(beta): beta from the +q axis, positive toward -d (JMAG,
    /// the source paper).
    FromQ,
    /// id = I cos(beta), iq = I sin(beta): beta from the +d axis, counter-clockwise.
    FromD,
    /// id = I sin(beta), iq = I cos(beta): beta from the +q axis, positive toward +d, so a
    /// field-weakening current has beta < 0 (FEMAG's "Angle I-Up", femagtools).
    Femag,
}

impl BetaConvention {
    /// Every convention, in the order messages list them.
    pub const ALL: [BetaConvention; 3] = [
        BetaConvention::FromQ,
        BetaConvention::FromD,
        BetaConvention::Femag,
    ];
    /// (id, iq) of the amplitude `i` (A) and phase `beta` (rad).
    pub fn to_dq(self, i: f64, beta: f64) -> (f64, f64) {
        match self {
            BetaConvention::FromQ => (-i * beta.sin(), i * beta.cos()),
            BetaConvention::FromD => (i * beta.cos(), i * beta.sin()),
            BetaConvention::Femag => (i * beta.sin(), i * beta.cos()),
        }
    }
    /// (I, beta) of a current (id, iq).
    pub fn to_polar(self, id: f64, iq: f64) -> (f64, f64) {
        let i = id.hypot(iq);
        match self {
            BetaConvention::FromQ => (i, (-id).atan2(iq)),
            BetaConvention::FromD => (i, iq.atan2(id)),
            BetaConvention::Femag => (i, id.atan2(iq)),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            BetaConvention::FromQ => "from-q",
            BetaConvention::FromD => "from-d",
            BetaConvention::Femag => "femag",
        }
    }
    pub fn formula(self) -> &'static str {
        match self {
            BetaConvention::FromQ => "id = -I sin(beta), iq = I cos(beta)",
            BetaConvention::FromD => "id = I cos(beta), iq = I sin(beta)",
            BetaConvention::Femag => "id = I sin(beta), iq = I cos(beta)",
        }
    }
}

/// The uniform (id, iq) grid a polar table is resampled onto, A.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resample {
    pub id: Range,
    pub iq: Range,
    /// Nodes along id and iq (at least 2 each).
    pub nodes: [usize; 2],
}

/// How an (I, beta) table (or a FEMAG run over current amplitude and angle) becomes a map in
/// (id, iq): `tables.beta` and `tables.resample`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Polar {
    /// The sign convention of beta: required for an (I, beta) table; for a FEMAG file it is
    /// FEMAG's, and when given it must be `Femag`.
    pub convention: Option<BetaConvention>,
    /// The (id, iq) grid; `None`: the largest rectangle inside the (I, beta) grid.
    pub resample: Option<Resample>,
}

/// What the front ends do with rotor positions that are not on one uniform period
/// (`tables.positions`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Positions {
    /// A last position after a short step whose values do not belong to it (FEMAG: phase
    /// currents of the next full step) is dropped, with a note; positions at a uniform step
    /// that does not divide the period are resampled onto the uniform period by
    /// trigonometric interpolation, with a note.
    #[default]
    DropPartial,
    /// Neither: the positions must be one uniform period (plus the repeated period end).
    Strict,
}

/// What the value columns hold.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// psi_d and psi_q.
    Flux { psi_d: Column, psi_q: Column },
    /// The apparent-inductance form: psi_d = Ld id + Psi, psi_q = Lq iq.
    Inductance {
        ld: Column,
        lq: Column,
        psi_m: Column,
    },
}

/// A documented repair of a noisy measured map (`tables.repair`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Repair {
    None,
    /// Passes of a [1 2 1]/4 filter along id and iq until every node is physically consistent.
    Smooth,
    /// Least change that makes psi_d rise along id and psi_q along iq (isotonic regression with
    /// a minimum slope).
    Monotone,
}

/// What a declared range that misses the grid is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridCheck {
    Error,
    Warn,
}

/// Everything the front ends need beyond [`TableSource`] (which keeps its layout for the code
/// that builds specs by hand): how currents and values are given, and the consistency checks.
/// [`load_all`] returns it with the spec; [`IngestOptions::from_source`] gives the defaults for a
/// CSV flux map in (id, iq).
#[derive(Clone, Debug, PartialEq)]
pub struct IngestOptions {
    pub currents: Currents,
    pub values: Values,
    pub repair: Repair,
    /// Allowed |mean T - 1.5 p (psi_d iq - psi_q id)|, % of the mean torque
    /// (`tables.torque_tolerance_pct`, see docs/spec.md).
    pub torque_tolerance_pct: f64,
    /// Plausible max |psi| over the map, Vs (`tables.flux_range_vs`).
    pub flux_range_vs: Range,
    /// Order of the dimensions of gridded .mat/JSON arrays (`"id"`, `"iq"`, `"theta"`).
    pub dims: Option<Vec<String>>,
    /// A declared current range that misses the grid: error or warning.
    pub grid_check: GridCheck,
    /// (I, beta) tables and FEMAG runs over (I, beta): the convention and the (id, iq) grid.
    pub polar: Polar,
    /// Rotor positions off one uniform period: dropped or resampled, or refused.
    pub positions: Positions,
}

impl IngestOptions {
    /// The defaults for `src`: its columns as a flux map in (id, iq), every check at its
    /// default.
    pub fn from_source(src: &TableSource) -> IngestOptions {
        IngestOptions {
            currents: Currents::Dq {
                id: src.columns.id.clone(),
                iq: src.columns.iq.clone(),
            },
            values: Values::Flux {
                psi_d: src.columns.psi_d.clone(),
                psi_q: src.columns.psi_q.clone(),
            },
            repair: Repair::None,
            torque_tolerance_pct: DEFAULT_TORQUE_TOLERANCE_PCT,
            flux_range_vs: DEFAULT_FLUX_RANGE_VS,
            dims: None,
            grid_check: GridCheck::Error,
            polar: Polar::default(),
            positions: Positions::DropPartial,
        }
    }
}

/// `tables.torque_tolerance_pct` when not given, %.
pub const DEFAULT_TORQUE_TOLERANCE_PCT: f64 = 2.0;
/// `tables.flux_range_vs` when not given, Vs.
pub const DEFAULT_FLUX_RANGE_VS: Range = Range { lo: 1e-4, hi: 10.0 };
/// `tables.snap_tolerance_a` when not given, A.
pub const DEFAULT_SNAP_A: f64 = 0.05;
/// `tables.snap_tolerance_deg` when not given, electrical deg.
pub const DEFAULT_SNAP_DEG: f64 = 0.05;
/// `tables.periodicity_tolerance` when not given, a fraction of the table's max |value|.
pub const DEFAULT_PERIODICITY_TOLERANCE: f64 = 0.02;
/// `inverter.dead_time_band_a` when not given, A.
pub const DEFAULT_DEAD_TIME_BAND_A: f64 = 2.0;
/// `target.table_bits` when not given (at most the word length); also the widest table of
/// [`crate::compress::Options::default`].
pub const DEFAULT_TABLE_BITS: u32 = 16;

impl Spec {
    /// Peak phase voltage the inverter can apply in the linear range, V.
    /// The largest |v| the voltage limit lets through: the circle's radius, or the hexagon's
    /// corner (2/3 Vdc) with space-vector PWM.
    pub fn vmax(&self) -> f64 {
        let vdc = self.vdc_max();
        match self.pwm.map(|p| p.modulation) {
            Some(Modulation::Svm) => 2.0 * vdc / 3.0,
            Some(Modulation::Sine) => vdc / 2.0,
            None => vdc / 3f64.sqrt(),
        }
    }

    /// The largest DC-link voltage the step sees: the measurement's full scale, or the
    /// constant `inverter.dc_link_v`.
    pub fn vdc_max(&self) -> f64 {
        match self.sensors.and_then(|s| s.dc_link) {
            Some(d) => d.max_v,
            None => self.vdc,
        }
    }
    /// Every input file the spec depends on (spec itself, tables), for rebuild tracking.
    pub fn inputs(&self) -> Vec<PathBuf> {
        vec![self.path.clone(), self.tables.file.clone()]
    }

    /// `d` about the spec key `key`: the spec file, the line and column where the key is set
    /// (when the spec sets it) and the key as the field.
    pub fn locate(&self, d: Diagnostic, key: &str) -> Diagnostic {
        let d = d.file(&self.path).field(key);
        match self.spans.at(key) {
            Some(p) => d.at(p.line, p.column),
            None => d,
        }
    }

    /// An input error about the spec key `key`, located ([`Spec::locate`]).
    pub fn diagnostic(&self, key: &str, message: impl Into<String>) -> Diagnostic {
        self.locate(Diagnostic::input(message), key)
    }

    /// A note about the spec key `key`, on its line.
    pub fn note(&self, key: &str, message: impl Into<String>) -> Note {
        Note {
            file: Some(self.path.clone()),
            line: self.spans.at(key).map(|p| p.line),
            message: message.into(),
        }
    }
}
