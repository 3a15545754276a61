//! The committed claims table cannot go stale: its coarsest column is recomputed here from fresh
//! runs with the table's own defaults and must agree within a stated tolerance: 1e-3 relative
//! (the table prints 4 significant digits, so a value that moved by round-off can print one unit
//! of the last digit differently), compared as numbers, never as text. A claim whose value is the
//! difference of two O(1) values is compared at an absolute 1e-4 instead ([`DIFFERENCES`]).

use gelcollapse::cli::reproduce::settings;
use gelcollapse::discretisation::{Limiter, TransportKind};
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::GridKind;
use gelcollapse::reproduction::compute_claims;
use gelcollapse::reproduction::table::section_heading;

/// Claims whose value is the difference of two O(1) values (speed/V_g at U = 10 and 50, each
/// about 1.0), where 1e-3 of the small difference is below the time error of its two terms:
/// restarting IDACalcIC from the consistent velocities (src/integrators/ida.rs) moved this one
/// from 0.002359 to 0.002369 at N = 250 (the fitted speeds by 1e-5 of V_g). 1e-4 is the
/// resolution of the two speeds at 4 significant digits.
const DIFFERENCES: &[(&str, f64)] = &[("linear-speed-independent-of-U", 1e-4)];

/// The section of `table` headed `heading`, up to the next section.
fn section<'a>(table: &'a str, heading: &str) -> &'a str {
    let start = table
        .find(heading)
        .unwrap_or_else(|| panic!("no section {heading:?} in the table"));
    let rest = &table[start + heading.len()..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn claims_table_coarsest_column_agrees_with_fresh_runs_for_every_section() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/reproduction.md");
    let table = std::fs::read_to_string(path).expect("docs/reproduction.md is committed");
    for (transport, grid) in [
        ((TransportKind::Upwind, Limiter::VanLeer), GridKind::Fixed),
        ((TransportKind::Muscl, Limiter::VanLeer), GridKind::Fixed),
        (
            (TransportKind::Upwind, Limiter::VanLeer),
            GridKind::Material,
        ),
    ] {
        let on = |cells: Vec<usize>| {
            let mut s = settings(cells, transport, SolverKind::Ida, 1e-6, None);
            s.grid = grid;
            s
        };
        let probe = on(vec![16]);
        let text = section(&table, &section_heading(&probe));
        let header = text
            .lines()
            .find(|l| l.starts_with("| claim |"))
            .expect("a header row");
        let columns: Vec<&str> = header.split('|').map(str::trim).collect();
        let (col, coarsest) = columns
            .iter()
            .enumerate()
            .find_map(|(i, c)| {
                c.strip_prefix("N = ")
                    .map(|n| (i, n.parse::<usize>().unwrap()))
            })
            .expect("an N column");
        let claims = compute_claims(&on(vec![coarsest])).unwrap();
        for claim in &claims {
            let row = text
                .lines()
                .find(|l| l.starts_with(&format!("| {} |", claim.id)))
                .unwrap_or_else(|| panic!("claim {} missing from the table", claim.id));
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let (table_value, fresh) = (cells[col], claim.values[&coarsest].as_str());
            let absolute = DIFFERENCES
                .iter()
                .find(|(id, _)| *id == claim.id)
                .map_or(1e-12, |&(_, tol)| tol);
            match (table_value.parse::<f64>(), fresh.parse::<f64>()) {
                (Ok(a), Ok(b)) => assert!(
                    (a - b).abs() <= 1e-3 * a.abs().max(b.abs()) + absolute,
                    "claim {} at N = {coarsest} ({}): table says {a}, fresh run gives {b}",
                    claim.id,
                    probe.transport_label()
                ),
                _ => assert_eq!(
                    table_value, fresh,
                    "claim {} at N = {coarsest} (not a number)",
                    claim.id
                ),
            }
        }
        assert!(text.contains("| three-regimes |"));
    }
}
