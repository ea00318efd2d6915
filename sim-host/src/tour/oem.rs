//! CCSDS Orbit Ephemeris Message (502.0-B-3) export of a trajectory, KVN
//! form, written with the `ccsds-ndm` crate: frame ICRF, time system TDB,
//! km and km/s; centre JUPITER for a tour (the Earth–Moon kind writes
//! EARTH through the same [`to_kvn`]).

use ccsds_ndm::common::{OdmHeader, StateVectorAcc};
use ccsds_ndm::messages::oem::{Oem, OemBody, OemData, OemMetadata, OemSegment};
use ccsds_ndm::traits::Ndm;
use ccsds_ndm::types::{Position, Velocity};
use guidance_core::Epoch;

/// Why no OEM was written.
#[derive(Debug, thiserror::Error)]
pub enum OemError {
    /// Fewer than two states.
    #[error("an OEM needs at least two states, got {0}")]
    TooFewStates(usize),
    /// The NDM library refused the message.
    #[error("OEM: {0}")]
    Ndm(String),
    /// The nominal could not be flown leg by leg for its states.
    #[error("OEM of the nominal: {0}")]
    Flow(#[from] crate::tour::uplink::UplinkError),
}

/// `2030-09-01T00:00:00.000000`: the epoch's TDB calendar form.
fn ccsds_epoch(e: Epoch) -> Result<ccsds_ndm::types::Epoch, OemError> {
    let iso = crate::physics::time::iso_tdb(e);
    let text = iso.trim_end_matches(" TDB");
    text.parse().map_err(|err| OemError::Ndm(format!("epoch {text}: {err:?}")))
}

/// The KVN text of an OEM for `object` with `states` (epoch, [r; v])
/// about `centre` (a CCSDS centre name: `JUPITER`, `EARTH`). The creation
/// date is the first state's epoch, so that the same trajectory always
/// gives the same file.
pub fn to_kvn(object: &str, centre: &str, states: &[(Epoch, [f64; 6])], comment: &str) -> Result<String, OemError> {
    let (Some(first), Some(last)) = (states.first(), states.last()) else { return Err(OemError::TooFewStates(states.len())) };
    if states.len() < 2 {
        return Err(OemError::TooFewStates(states.len()));
    }
    let mut vectors = Vec::with_capacity(states.len());
    for (t, x) in states {
        vectors.push(
            StateVectorAcc::builder()
                .epoch(ccsds_epoch(*t)?)
                .x(Position::new(x[0], None))
                .y(Position::new(x[1], None))
                .z(Position::new(x[2], None))
                .x_dot(Velocity::new(x[3], None))
                .y_dot(Velocity::new(x[4], None))
                .z_dot(Velocity::new(x[5], None))
                .build(),
        );
    }
    let metadata = OemMetadata::builder()
        .object_name(object)
        .object_id("UNKNOWN")
        .center_name(centre)
        .ref_frame("ICRF")
        .time_system("TDB")
        .start_time(ccsds_epoch(first.0)?)
        .stop_time(ccsds_epoch(last.0)?)
        .build();
    let oem = Oem::builder()
        .version("2.0")
        .header(OdmHeader::builder().comment(vec![comment.to_string()]).creation_date(ccsds_epoch(first.0)?).originator("sim-host").build())
        .body(
            OemBody::builder()
                .segment(vec![OemSegment::builder().metadata(metadata).data(OemData::builder().state_vector(vectors).build()).build()])
                .build(),
        )
        .build();
    oem.to_kvn().map_err(|e| OemError::Ndm(e.to_string()))
}

/// OEM sampling of a nominal: hourly, every 2 minutes within 3 hours of
/// each C/A.
fn nominal_epochs(n: &crate::tour::nominal::Nominal) -> Vec<Epoch> {
    let (a, b) = (n.spec.start.0, n.spec.end.0);
    let mut v: Vec<f64> = (0..).map(|k| a + 3600.0 * k as f64).take_while(|t| *t <= b).collect();
    for e in &n.events {
        v.extend((-90..=90).map(|k| e.epoch.0.round() + 120.0 * k as f64).filter(|t| *t > a && *t < b));
    }
    v.sort_by(f64::total_cmp);
    v.dedup();
    v.into_iter().map(Epoch).collect()
}

/// The OEM of nominal `n`, flown leg by leg on `eph`
/// ([`crate::tour::uplink::NominalFlow`]) at `nominal_epochs`.
pub fn nominal_kvn(n: &crate::tour::nominal::Nominal, eph: &dyn crate::physics::ephemeris::Ephemeris) -> Result<String, OemError> {
    let epochs = nominal_epochs(n);
    let states = crate::tour::uplink::NominalFlow::new(n, eph).and_then(|f| f.states(&epochs))?;
    let rows: Vec<(Epoch, [f64; 6])> = epochs.into_iter().zip(states).collect();
    let comment = format!("{} nominal of sim-host, ephemeris: {}", n.spec.name, n.ephemeris);
    to_kvn(&n.spec.spacecraft, "JUPITER", &rows, &comment)
}
