//! `sim-host cut`: the CUT quadrature rules, one in full or for which
//! dimensions each has every weight positive.

use crate::cli::Error;
use sim_host::uq::cut::{positive_dimensions, CutError, CutRule};

#[derive(clap::Args)]
pub struct Args {
    /// 4 or 6.
    #[arg(long, default_value_t = 6)]
    order: u32,
    /// Dimension d.
    #[arg(long)]
    dim: Option<usize>,
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { order, dim } = args;
    match dim {
        Some(d) => {
            let r = CutRule::new(order, d)?;
            let names = ["r1", "r2", "r3"];
            println!("CUT{order} in {d} dimensions: {} points (exact to degree {})", r.points.len(), r.exact_degree());
            for (n, x) in names.iter().zip(&r.radii) {
                println!("  {n} = {x:.15}");
            }
            for (k, w) in r.weights.iter().enumerate() {
                println!("  w{k} = {w:.15e}");
            }
            println!("largest moment residual over every monomial of degree ≤ {}: {:.3e}", r.exact_degree(), r.moment_residual());
        }
        None => {
            let ok = positive_dimensions(order);
            if order != 4 && order != 6 {
                return Err(CutError::UnknownOrder(order).into());
            }
            println!("{:>3} {:>7} {:>14}", "d", "points", "w0");
            for d in 1..=16 {
                match ok.contains(&d).then(|| CutRule::new(order, d)) {
                    Some(Ok(r)) => println!("{d:>3} {:>7} {:>14.6e}", r.points.len(), r.weights[0]),
                    _ => println!("{d:>3} {:>7} {:>14}", CutRule::expected_points(order, d), "no positive solution"),
                }
            }
        }
    }
    Ok(())
}
