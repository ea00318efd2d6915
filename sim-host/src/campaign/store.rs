//! Per-sample results as parquet (zstd), one row per sample and law, one
//! file per part of the campaign, written atomically: a temporary file in
//! the same directory, fsync'd, renamed, the directory fsync'd.
//!
//! Columns (flat, for pandas; `K` TCMs, flyby labels `L`):
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `sample` | u64 | sample index; its draws come from (seed, sample) |
//! | `law` | utf8 | `tg` or `dg` |
//! | `error` | utf8 | empty when the sample flew; else why it did not |
//! | `total_dv_mps` | f64 | Σ‖Δv_k‖ over the TCMs, m/s |
//! | `tcmK_dvx_mps`, `_dvy_`, `_dvz_` | f64 | commanded Δv of TCM K (1-based), ICRF, m/s |
//! | `tcmK_mps` | f64 | its magnitude, m/s |
//! | `tcmK_status` | u32 | the executive's status word after that cut-off |
//! | `L_epoch_s` | f64 | located C/A epoch − nominal C/A epoch, s |
//! | `L_altitude_km` | f64 | C/A altitude − nominal, km |
//! | `L_latitude_deg` | f64 | C/A latitude − nominal, degrees |
//! | `final_position_error_km` | f64 | ‖r − r_nominal‖ at the phase end, km |
//! | `final_velocity_error_mps` | f64 | ‖v − v_nominal‖ at the phase end, m/s |
//! | `arrival_epoch_s` | f64 | Earth–Moon kind: the halo-arrival event's epoch − the nominal arrival, s |
//! | `him_dvx_mps`, `_dvy_`, `_dvz_`, `him_mps` | f64 | Earth–Moon kind: the HIM there (the quasi-halo's velocity less the truth's), ICRF, and its magnitude, m/s |
//! | `arrival_x_km`, `_y_`, `_z_` | f64 | Earth–Moon kind: the truth less the quasi-halo there, on the synodic axes (x̂ Earth to Moon, ẑ the Moon's orbit normal), km |
//! | `propellant_kg`, `final_mass_kg` | f64 | low-thrust kind: the cold gas the TCMs' corrections burnt (the stochastic propellant), and the mass at arrival, kg |
//! | `tcmK_nees` | f64 | NEES `eᵀP⁻¹e` of the fix at arc K's end (χ²(6) if consistent) |
//! | `tcmK_err_{r,t,n}_km`, `_sig_` | f64 | its position error and 1σ, radial / along / cross-track of the nominal, km |
//! | `tcmK_err_{r,t,n}_mps`, `_sig_` | f64 | the same for velocity, m/s |
//! | `tcmK_los_sig_{l,a,c}_km`, `_mps` | f64 | 1σ on the Earth line-of-sight / along / cross axes (the surrogate's frame) |
//! | `meas_used`, `meas_rejected` | u32 | measurements the filter used, and the gate rejected |
//! | `outliers_planted`, `outliers_rejected` | u32 | outliers the simulator planted, and those the gate rejected |
//! | `hist_{q}` | list of f32 | with the filter: the first 13 knowledge numbers (`nees`, `err_r_km` … `sig_n_mps`) after each slot of the tracking schedule, in the order of `campaign.json`'s `history` |
//! | `tcmK_guidance` | u32 | what TCM K was linearised about: 0 the nominal (as set), 1 a ground update's reference, 2 the nominal after a failed update, 3 a reference, with the rows of flybys it did not reach about the nominal, 4 a reference, stopped at its best pass when a later one diverged |
//! | `tcmK_misses` | list of f64 | re-centred: the reference's largest miss after each ground pass (TG: `max |w f|` in row tolerances; DG: position at the next guidance epoch, km) |
//! | `guidance_notes` | utf8 | why updates failed, per TCM; empty when none did |
//!
//! With the surrogate the knowledge columns hold the surrogate's error and
//! covariance and the measurement counts are 0. In a campaign of the
//! Earth–Moon kind the phase ends at the arrival on the quasi-halo: the
//! final position error is the distance to it there, the final velocity
//! error `‖HIM‖`, and there are no flyby columns. In one of the low-thrust
//! kind it ends at the rendezvous: the final errors are the truth less the
//! nominal there.
//!
//! Failed samples carry NaN in every number. The file's key-value
//! metadata holds `campaign` (the campaign's fingerprint) and `part`.

use crate::tour::uplink::Law;
use arrow_array::types::{Float32Type, Float64Type};
use arrow_array::{Array, ArrayRef, Float32Array, Float64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One sample flown with one law.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Sample index.
    pub sample: u64,
    /// Law.
    pub law: Law,
    /// Empty when flown; else the reason it was not.
    pub error: String,
    /// Σ‖Δv_k‖, m/s.
    pub total_dv_mps: f64,
    /// Commanded Δv per TCM, m/s.
    pub tcm_dv_mps: Vec<[f64; 3]>,
    /// Status word per TCM.
    pub tcm_status: Vec<u32>,
    /// Per flyby: C/A epoch error (s), altitude error (km), latitude error (deg).
    pub flybys: Vec<[f64; 3]>,
    /// Final position error, km.
    pub final_position_error_km: f64,
    /// Final velocity error, m/s.
    pub final_velocity_error_mps: f64,
    /// Knowledge at each arc end, [`KNOWLEDGE_COLUMNS`] in order.
    pub knowledge: Vec<[f64; KNOWLEDGE]>,
    /// Measurements used, rejected, outliers planted, outliers rejected.
    pub tracking: [u32; 4],
    /// With the filter: the knowledge after each schedule slot, the first
    /// [`HISTORY`] of [`KNOWLEDGE_COLUMNS`] (f32: a plot's precision).
    pub history: Vec<[f32; HISTORY]>,
    /// How each TCM's guidance was linearised.
    pub guidance: GuidanceColumns,
    /// Earth–Moon kind: the arrival on the quasi-halo.
    pub arrival: Option<ArrivalColumns>,
    /// Low-thrust kind: the propellant.
    pub propellant: Option<PropellantColumns>,
}

/// The propellant of a record of the low-thrust kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropellantColumns {
    /// The cold gas the TCMs' corrections burnt (the stochastic
    /// propellant), kg.
    pub stochastic_kg: f64,
    /// The mass at arrival, kg.
    pub final_mass_kg: f64,
}

impl PropellantColumns {
    /// A failed sample's.
    pub const FAILED: PropellantColumns = PropellantColumns { stochastic_kg: f64::NAN, final_mass_kg: f64::NAN };
}

impl Record {
    /// Sample `sample` of `law`, failed for `error`: NaN in every number of
    /// `layout`'s columns.
    pub fn failed(sample: u64, law: Law, error: String, layout: &Layout) -> Record {
        let k = layout.tcms;
        Record {
            sample,
            law,
            error,
            total_dv_mps: f64::NAN,
            tcm_dv_mps: vec![[f64::NAN; 3]; k],
            tcm_status: vec![0; k],
            flybys: vec![[f64::NAN; 3]; layout.flybys.len()],
            final_position_error_km: f64::NAN,
            final_velocity_error_mps: f64::NAN,
            knowledge: vec![[f64::NAN; KNOWLEDGE]; k],
            tracking: [0; 4],
            history: vec![[f32::NAN; HISTORY]; layout.history],
            guidance: GuidanceColumns::failed(k),
            arrival: layout.arrival.then_some(ArrivalColumns::FAILED),
            propellant: layout.propellant.then_some(PropellantColumns::FAILED),
        }
    }
}

/// The arrival of a record of the Earth–Moon kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrivalColumns {
    /// The halo-arrival event's epoch less the nominal arrival, s.
    pub epoch_s: f64,
    /// The HIM, ICRF, m/s.
    pub him_mps: [f64; 3],
    /// The truth less the quasi-halo, on the synodic axes, km.
    pub synodic_km: [f64; 3],
}

impl ArrivalColumns {
    /// A failed sample's.
    pub const FAILED: ArrivalColumns = ArrivalColumns { epoch_s: f64::NAN, him_mps: [f64::NAN; 3], synodic_km: [f64::NAN; 3] };
}

/// The guidance columns of a record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GuidanceColumns {
    /// Per TCM: [`GuidanceColumns::NOMINAL`], `RECENTRED` or `FELL_BACK`.
    pub mode: Vec<u32>,
    /// Per TCM: the reference's largest miss after each pass.
    pub misses: Vec<Vec<f64>>,
    /// Why updates failed.
    pub notes: String,
}

impl GuidanceColumns {
    /// Linearised about the nominal, as the law is set.
    pub const NOMINAL: u32 = 0;
    /// Linearised about a ground update's reference.
    pub const RECENTRED: u32 = 1;
    /// Re-centring failed; the nominal rows were flown.
    pub const FELL_BACK: u32 = 2;
    /// Re-centred, with the rows of flybys the reference did not reach
    /// about the nominal.
    pub const PARTLY: u32 = 3;
    /// Re-centred, a pass diverged: the best update before it was flown.
    pub const STALLED: u32 = 4;

    /// The columns of `tcms` TCMs flown about the nominal, without a
    /// ground pass.
    pub fn nominal(tcms: usize) -> GuidanceColumns {
        GuidanceColumns { mode: vec![GuidanceColumns::NOMINAL; tcms], misses: vec![Vec::new(); tcms], notes: String::new() }
    }

    /// The columns of a failed sample with `tcms` TCMs.
    pub fn failed(tcms: usize) -> GuidanceColumns {
        GuidanceColumns::nominal(tcms)
    }
}

/// Knowledge numbers per history point: NEES, then the RTN errors and 1σ
/// of position and velocity ([`KNOWLEDGE_COLUMNS`]`[..HISTORY]`).
pub const HISTORY: usize = 13;

/// A knowledge point as its first [`HISTORY`] numbers: NEES, position
/// error and 1σ, velocity error and 1σ.
fn numbers(k: &crate::navigation::knowledge::Knowledge) -> [f64; HISTORY] {
    let mut v = [0.0; HISTORY];
    let parts = [&[k.nees][..], &k.err_km, &k.sigma_km, &k.err_mps, &k.sigma_mps];
    for (slot, x) in v.iter_mut().zip(parts.iter().flat_map(|p| p.iter())) {
        *slot = *x;
    }
    v
}

/// A history point, [`KNOWLEDGE_COLUMNS`]`[..HISTORY]`.
pub fn history_row(k: &crate::navigation::knowledge::Knowledge) -> [f32; HISTORY] {
    numbers(k).map(|x| x as f32)
}

/// Knowledge numbers per arc end.
pub const KNOWLEDGE: usize = 19;

/// Column suffixes of the knowledge numbers of an arc end.
pub const KNOWLEDGE_COLUMNS: [&str; KNOWLEDGE] = [
    "nees",
    "err_r_km",
    "err_t_km",
    "err_n_km",
    "sig_r_km",
    "sig_t_km",
    "sig_n_km",
    "err_r_mps",
    "err_t_mps",
    "err_n_mps",
    "sig_r_mps",
    "sig_t_mps",
    "sig_n_mps",
    "los_sig_l_km",
    "los_sig_a_km",
    "los_sig_c_km",
    "los_sig_l_mps",
    "los_sig_a_mps",
    "los_sig_c_mps",
];

/// Columns of the measurement counts.
pub const TRACKING_COLUMNS: [&str; 4] = ["meas_used", "meas_rejected", "outliers_planted", "outliers_rejected"];

/// An arc end's knowledge as [`KNOWLEDGE_COLUMNS`]: the RTN numbers,
/// then the line-of-sight 1σ.
pub fn knowledge_row(a: &crate::navigation::knowledge::ArcEnd) -> [f64; KNOWLEDGE] {
    let l = &a.los;
    let mut v = [0.0; KNOWLEDGE];
    for (slot, x) in v.iter_mut().zip(numbers(&a.rtn).iter().chain(&l.sigma_km).chain(&l.sigma_mps)) {
        *slot = *x;
    }
    v
}

/// The shape of a campaign's records: TCM count and flyby labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// TCMs per sample.
    pub tcms: usize,
    /// Flyby labels in order.
    pub flybys: Vec<String>,
    /// History points per record (0: no history columns).
    pub history: usize,
    /// The arrival columns (the Earth–Moon kind).
    pub arrival: bool,
    /// The propellant columns (the low-thrust kind).
    pub propellant: bool,
}

/// A parquet file that cannot be read as a part of this campaign.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Parquet or arrow refused it.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
}

/// The item of a `hist_*` list column: f32, never null.
fn history_item() -> Arc<Field> {
    Arc::new(Field::new_list_field(DataType::Float32, false))
}

/// The item of a `tcmK_misses` list column: f64, never null.
fn misses_item() -> Arc<Field> {
    Arc::new(Field::new_list_field(DataType::Float64, false))
}

const FLYBY_QUANTITIES: [&str; 3] = ["epoch_s", "altitude_km", "latitude_deg"];

/// The propellant columns, in order.
const PROPELLANT_COLUMNS: [&str; 2] = ["propellant_kg", "final_mass_kg"];

/// The arrival columns, in order.
const ARRIVAL_COLUMNS: [&str; 8] =
    ["arrival_epoch_s", "him_dvx_mps", "him_dvy_mps", "him_dvz_mps", "him_mps", "arrival_x_km", "arrival_y_km", "arrival_z_km"];

impl Layout {
    fn columns(&self) -> Vec<(String, DataType)> {
        let mut c = vec![("sample".into(), DataType::UInt64), ("law".into(), DataType::Utf8), ("error".into(), DataType::Utf8)];
        c.push(("total_dv_mps".into(), DataType::Float64));
        for k in 1..=self.tcms {
            for a in ["dvx", "dvy", "dvz"] {
                c.push((format!("tcm{k}_{a}_mps"), DataType::Float64));
            }
            c.push((format!("tcm{k}_mps"), DataType::Float64));
            c.push((format!("tcm{k}_status"), DataType::UInt32));
        }
        for l in &self.flybys {
            for q in FLYBY_QUANTITIES {
                c.push((format!("{l}_{q}"), DataType::Float64));
            }
        }
        c.push(("final_position_error_km".into(), DataType::Float64));
        c.push(("final_velocity_error_mps".into(), DataType::Float64));
        if self.arrival {
            c.extend(ARRIVAL_COLUMNS.iter().map(|q| (q.to_string(), DataType::Float64)));
        }
        if self.propellant {
            c.extend(PROPELLANT_COLUMNS.iter().map(|q| (q.to_string(), DataType::Float64)));
        }
        for k in 1..=self.tcms {
            c.extend(KNOWLEDGE_COLUMNS.iter().map(|q| (format!("tcm{k}_{q}"), DataType::Float64)));
        }
        c.extend(TRACKING_COLUMNS.iter().map(|q| (q.to_string(), DataType::UInt32)));
        if self.history > 0 {
            c.extend(KNOWLEDGE_COLUMNS[..HISTORY].iter().map(|q| (format!("hist_{q}"), DataType::List(history_item()))));
        }
        for k in 1..=self.tcms {
            c.push((format!("tcm{k}_guidance"), DataType::UInt32));
            c.push((format!("tcm{k}_misses"), DataType::List(misses_item())));
        }
        c.push(("guidance_notes".into(), DataType::Utf8));
        c
    }

    /// The arrow schema.
    pub fn schema(&self) -> Schema {
        Schema::new(self.columns().into_iter().map(|(n, t)| Field::new(n, t, false)).collect::<Vec<_>>())
    }

    fn batch(&self, rows: &[Record]) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let f = |g: &dyn Fn(&Record) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) };
        let mut cols: Vec<ArrayRef> = vec![
            Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.sample))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.law.name()))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.error.as_str()))),
            f(&|r| r.total_dv_mps),
        ];
        for k in 0..self.tcms {
            let dv = |r: &Record| r.tcm_dv_mps.get(k).copied().unwrap_or([f64::NAN; 3]);
            for a in 0..3 {
                cols.push(f(&|r| dv(r)[a]));
            }
            cols.push(f(&|r| {
                let d = dv(r);
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            }));
            cols.push(Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.tcm_status.get(k).copied().unwrap_or(0)))));
        }
        for e in 0..self.flybys.len() {
            for q in 0..3 {
                cols.push(f(&|r| r.flybys.get(e).map_or(f64::NAN, |v| v[q])));
            }
        }
        cols.push(f(&|r| r.final_position_error_km));
        cols.push(f(&|r| r.final_velocity_error_mps));
        if self.arrival {
            let a = |r: &Record| r.arrival.unwrap_or(ArrivalColumns::FAILED);
            cols.push(f(&|r| a(r).epoch_s));
            for q in 0..3 {
                cols.push(f(&|r| a(r).him_mps[q]));
            }
            cols.push(f(&|r| a(r).him_mps.iter().map(|v| v * v).sum::<f64>().sqrt()));
            for q in 0..3 {
                cols.push(f(&|r| a(r).synodic_km[q]));
            }
        }
        if self.propellant {
            let p = |r: &Record| r.propellant.unwrap_or(PropellantColumns::FAILED);
            cols.push(f(&|r| p(r).stochastic_kg));
            cols.push(f(&|r| p(r).final_mass_kg));
        }
        for k in 0..self.tcms {
            for q in 0..KNOWLEDGE {
                cols.push(f(&|r| r.knowledge.get(k).map_or(f64::NAN, |v| v[q])));
            }
        }
        for q in 0..4 {
            cols.push(Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.tracking[q]))));
        }
        if self.history > 0 {
            for q in 0..HISTORY {
                let lists = rows
                    .iter()
                    .map(|r| Some((0..self.history).map(|i| Some(r.history.get(i).map_or(f32::NAN, |v| v[q]))).collect::<Vec<_>>()));
                let (_, offsets, values, nulls) = ListArray::from_iter_primitive::<Float32Type, _, _>(lists).into_parts();
                cols.push(Arc::new(ListArray::try_new(history_item(), offsets, values, nulls)?));
            }
        }
        for k in 0..self.tcms {
            cols.push(Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.guidance.mode.get(k).copied().unwrap_or(0)))));
            let lists = rows.iter().map(|r| Some(r.guidance.misses.get(k).map_or_else(Vec::new, |m| m.iter().map(|v| Some(*v)).collect())));
            let (_, offsets, values, nulls) = ListArray::from_iter_primitive::<Float64Type, _, _>(lists).into_parts();
            cols.push(Arc::new(ListArray::try_new(misses_item(), offsets, values, nulls)?));
        }
        cols.push(Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.guidance.notes.as_str()))));
        RecordBatch::try_new(Arc::new(self.schema()), cols)
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { path: path.to_path_buf(), source }
}

fn format_err(path: &Path) -> impl Fn(String) -> StoreError + '_ {
    move |message| StoreError::Format { path: path.to_path_buf(), message }
}

/// Write `rows` to `path` atomically with `metadata` (key, value) pairs.
pub fn write_part(path: &Path, layout: &Layout, rows: &[Record], metadata: &[(&str, String)]) -> Result<(), StoreError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let bad = format_err(path);
    let batch = layout.batch(rows).map_err(|e| bad(e.to_string()))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).map_err(|e| bad(e.to_string()))?))
        .set_key_value_metadata(Some(metadata.iter().map(|(k, v)| KeyValue::new((*k).to_string(), v.clone())).collect()))
        .build();
    let file = File::create(&tmp).map_err(io(&tmp))?;
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| bad(e.to_string()))?;
    w.write(&batch).map_err(|e| bad(e.to_string()))?;
    let mut file = w.into_inner().map_err(|e| bad(e.to_string()))?;
    file.flush().map_err(io(&tmp))?;
    file.sync_all().map_err(io(&tmp))?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(io(path))?;
    File::open(dir).and_then(|d| d.sync_all()).map_err(io(dir))?;
    Ok(())
}

/// The key-value metadata of a part file.
pub fn read_metadata(path: &Path) -> Result<Vec<(String, String)>, StoreError> {
    let file = File::open(path).map_err(io(path))?;
    let b = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| format_err(path)(e.to_string()))?;
    let kv = b.metadata().file_metadata().key_value_metadata().cloned().unwrap_or_default();
    Ok(kv.into_iter().map(|k| (k.key, k.value.unwrap_or_default())).collect())
}

/// Read a part file written with `layout`.
pub fn read_part(path: &Path, layout: &Layout) -> Result<Vec<Record>, StoreError> {
    let bad = format_err(path);
    let file = File::open(path).map_err(io(path))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file).and_then(|b| b.build()).map_err(|e| bad(e.to_string()))?;
    let want = layout.schema();
    let mut out = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| bad(e.to_string()))?;
        if batch.schema().fields() != want.fields() {
            return Err(bad("columns differ from this campaign's layout".into()));
        }
        let col = |i: usize| batch.column(i).as_ref();
        let u64s = |i| col(i).as_any().downcast_ref::<UInt64Array>().ok_or_else(|| bad(format!("column {i}: not u64")));
        let u32s = |i| col(i).as_any().downcast_ref::<UInt32Array>().ok_or_else(|| bad(format!("column {i}: not u32")));
        let strs = |i| col(i).as_any().downcast_ref::<StringArray>().ok_or_else(|| bad(format!("column {i}: not utf8")));
        let f64s = |i| col(i).as_any().downcast_ref::<Float64Array>().ok_or_else(|| bad(format!("column {i}: not f64")));
        let (sample, law, error, total) = (u64s(0)?, strs(1)?, strs(2)?, f64s(3)?);
        for r in 0..batch.num_rows() {
            let law = Law::from_name(law.value(r)).ok_or_else(|| bad(format!("row {r}: unknown law {:?}", law.value(r))))?;
            let mut c = 4;
            let mut tcm_dv_mps = Vec::with_capacity(layout.tcms);
            let mut tcm_status = Vec::with_capacity(layout.tcms);
            for _ in 0..layout.tcms {
                tcm_dv_mps.push([f64s(c)?.value(r), f64s(c + 1)?.value(r), f64s(c + 2)?.value(r)]);
                tcm_status.push(u32s(c + 4)?.value(r));
                c += 5;
            }
            let mut flybys = Vec::with_capacity(layout.flybys.len());
            for _ in 0..layout.flybys.len() {
                flybys.push([f64s(c)?.value(r), f64s(c + 1)?.value(r), f64s(c + 2)?.value(r)]);
                c += 3;
            }
            let (fp, fv) = (f64s(c)?.value(r), f64s(c + 1)?.value(r));
            c += 2;
            let arrival = if layout.arrival {
                let a = ArrivalColumns {
                    epoch_s: f64s(c)?.value(r),
                    him_mps: [f64s(c + 1)?.value(r), f64s(c + 2)?.value(r), f64s(c + 3)?.value(r)],
                    synodic_km: [f64s(c + 5)?.value(r), f64s(c + 6)?.value(r), f64s(c + 7)?.value(r)],
                };
                c += ARRIVAL_COLUMNS.len();
                Some(a)
            } else {
                None
            };
            let propellant = if layout.propellant {
                let p = PropellantColumns { stochastic_kg: f64s(c)?.value(r), final_mass_kg: f64s(c + 1)?.value(r) };
                c += PROPELLANT_COLUMNS.len();
                Some(p)
            } else {
                None
            };
            let mut knowledge = Vec::with_capacity(layout.tcms);
            for _ in 0..layout.tcms {
                let mut v = [0.0; KNOWLEDGE];
                for (q, slot) in v.iter_mut().enumerate() {
                    *slot = f64s(c + q)?.value(r);
                }
                knowledge.push(v);
                c += KNOWLEDGE;
            }
            let mut tracking = [0u32; 4];
            for (q, slot) in tracking.iter_mut().enumerate() {
                *slot = u32s(c + q)?.value(r);
            }
            c += 4;
            let mut history = vec![[0.0f32; HISTORY]; layout.history];
            if layout.history > 0 {
                for q in 0..HISTORY {
                    let list =
                        col(c + q).as_any().downcast_ref::<ListArray>().ok_or_else(|| bad(format!("column {}: not a list", c + q)))?;
                    let item = list.value(r);
                    let v = item.as_any().downcast_ref::<Float32Array>().ok_or_else(|| bad(format!("column {}: not f32", c + q)))?;
                    if v.len() != layout.history {
                        return Err(bad(format!("row {r}: {} history points, the campaign has {}", v.len(), layout.history)));
                    }
                    for (h, x) in history.iter_mut().zip(v.values().iter()) {
                        h[q] = *x;
                    }
                }
                c += HISTORY;
            }
            let mut guidance = GuidanceColumns::default();
            for _ in 0..layout.tcms {
                guidance.mode.push(u32s(c)?.value(r));
                let list = col(c + 1).as_any().downcast_ref::<ListArray>().ok_or_else(|| bad(format!("column {}: not a list", c + 1)))?;
                let item = list.value(r);
                let v = item.as_any().downcast_ref::<Float64Array>().ok_or_else(|| bad(format!("column {}: not f64", c + 1)))?;
                guidance.misses.push(v.values().to_vec());
                c += 2;
            }
            guidance.notes = strs(c)?.value(r).to_string();
            out.push(Record {
                sample: sample.value(r),
                law,
                error: error.value(r).to_string(),
                total_dv_mps: total.value(r),
                tcm_dv_mps,
                tcm_status,
                flybys,
                final_position_error_km: fp,
                final_velocity_error_mps: fv,
                knowledge,
                tracking,
                history,
                guidance,
                arrival,
                propellant,
            });
        }
    }
    Ok(out)
}
