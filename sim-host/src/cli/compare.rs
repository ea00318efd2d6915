//! `sim-host compare`: finished campaigns side by side, as a table and
//! as HTML.

use crate::cli::error::{read, write};
use crate::cli::Error;
use sim_host::campaign::compare::{differences, html, text, Compared};
use sim_host::campaign::summary::Summary;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Campaign directories with a summary.json.
    #[arg(required = true, num_args = 2..)]
    dirs: Vec<PathBuf>,
    /// HTML output.
    #[arg(long, default_value = "compare.html")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { dirs, out } = args;
    let mut c = Vec::new();
    for (k, d) in dirs.iter().enumerate() {
        if dirs[..k].contains(d) {
            return Err(Error::Refused(format!("{} is given twice: compare different campaigns", d.display())));
        }
        let path = d.join("summary.json");
        if !path.exists() && d.join("campaign.json").exists() {
            return Err(Error::Refused(format!(
                "{}: the campaign is not finished (no summary.json); see sim-host status {}",
                d.display(),
                d.display()
            )));
        }
        let summary: Summary =
            serde_json::from_str(&read(&path)?).map_err(|source| Error::Json { what: path.display().to_string(), source })?;
        let label = d.file_name().map_or_else(|| d.display().to_string(), |n| n.to_string_lossy().into_owned());
        c.push(Compared { label, summary });
    }
    for d in differences(&c) {
        eprintln!("note: {d}");
    }
    let table = text(&c);
    println!("{table}");
    write(&out, html(&c))?;
    let width = table.lines().map(|l| l.chars().count()).max().unwrap_or(0);
    if width > 120 {
        eprintln!("wrote {}: the table above is {width} columns wide, the same table there as HTML", out.display());
    } else {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
