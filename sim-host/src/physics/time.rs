//! TDB epochs in ISO 8601 form, through hifitime: `2030-09-01T00:00:00 TDB`.
//! Inside, an epoch is [`guidance_core::Epoch`], TDB seconds past J2000
//! (2000-01-01T12:00:00 TDB).

use guidance_core::Epoch;
use hifitime::TimeScale;

/// Why an epoch string was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EpochError {
    /// Not an ISO epoch hifitime reads.
    #[error("'{text}' is not an ISO 8601 epoch (e.g. 2030-09-01T00:00:00 TDB): {reason}")]
    Unreadable {
        /// The text given.
        text: String,
        /// hifitime's reason.
        reason: String,
    },
}

/// `epoch` as `YYYY-MM-DDThh:mm:ss.ssssss TDB`.
pub fn iso_tdb(epoch: Epoch) -> String {
    let e = hifitime::Epoch::from_tdb_seconds(epoch.0).to_time_scale(TimeScale::TDB);
    format!("{} TDB", e.to_isoformat())
}

/// Read an ISO epoch; the time scale is the one written after it (TDB if
/// none: the simulator's scale), converted to TDB seconds past J2000.
pub fn parse_epoch(text: &str) -> Result<Epoch, EpochError> {
    let t = text.trim();
    let (stamp, scale) = t.split_once(' ').unwrap_or((t, "TDB"));
    let stamp = if stamp.contains('T') { stamp.to_string() } else { format!("{stamp}T00:00:00") };
    let with_scale = if stamp.ends_with('Z') { stamp } else { format!("{stamp} {}", scale.trim()) };
    let e: hifitime::Epoch =
        with_scale.parse().map_err(|e: hifitime::HifitimeError| EpochError::Unreadable { text: text.into(), reason: e.to_string() })?;
    Ok(Epoch(e.to_tdb_seconds()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn j2000_and_the_phase_start_print_and_parse() {
        assert_eq!(iso_tdb(Epoch(0.0)), "2000-01-01T12:00:00.000000 TDB");
        assert_eq!(iso_tdb(Epoch(967_723_200.0)), "2030-09-01T00:00:00.000000 TDB");
        assert_eq!(parse_epoch("2030-09-01T00:00:00").unwrap(), Epoch(967_723_200.0));
        assert_eq!(parse_epoch("2030-09-01T00:00:00 TDB").unwrap(), Epoch(967_723_200.0));
        assert_eq!(parse_epoch("2030-09-01").unwrap(), Epoch(967_723_200.0));
        assert!(parse_epoch("2030-13-45").unwrap_err().to_string().contains("2030-13-45"));
    }
}
