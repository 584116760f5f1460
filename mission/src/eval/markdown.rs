//! `eval.md`: the campaign row of an evaluation and, for generated missions, the table by
//! family (RELIABILITY.md's "Generated missions").

use crate::eval::{EvalReport, Stats};

/// How many failing seeds a row of the family table lists before it counts the rest.
const SEEDS_LISTED: usize = 15;

fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "-".into()
    } else {
        format!("{a}/{b} ({:.1}%)", 100.0 * a as f64 / b as f64)
    }
}

fn stats2(s: &Stats) -> String {
    if s.n == 0 {
        "-".into()
    } else {
        format!("{:.3} / {:.3}", s.median, s.min)
    }
}

fn stats3(s: &Stats, f: impl Fn(&Stats) -> [f64; 3]) -> String {
    if s.n == 0 {
        "-".into()
    } else {
        let [a, b, c] = f(s);
        format!("{a:.2} / {b:.2} / {c:.2}")
    }
}

impl EvalReport {
    /// `eval.md`: the campaign table's header and this evaluation's row; for generated
    /// missions also one row per family, then the family table.
    pub fn markdown(&self) -> String {
        let mut t = format!("{}\n{}\n", Self::markdown_header(), self.markdown_row());
        for f in &self.by_family {
            t += &f.report.markdown_row();
            t.push('\n');
        }
        if !self.by_family.is_empty() {
            t.push('\n');
            t += &self.family_table();
        }
        t
    }

    /// The table by family: success, powered collisions, clearance, detection latency,
    /// healthy robots taken out, failing seeds; the last row is the whole evaluation.
    pub fn family_table(&self) -> String {
        let mut t = String::from(
            "| family | N | success | runs with powered collisions | min powered clearance m, \
             obstacle (median / min) | robots (median / min) | faults detected | detection latency s \
             (median / p95 / max) | healthy robots taken out (runs) | failing seeds |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
        );
        let row = |name: &str, r: &EvalReport| {
            let mut seeds: Vec<String> = r
                .failures
                .iter()
                .chain(&r.errors)
                .take(SEEDS_LISTED)
                .map(|f| f.seed.to_string())
                .collect();
            let failing = r.failures.len() + r.errors.len();
            if failing > SEEDS_LISTED {
                seeds.push(format!("... ({} more)", failing - SEEDS_LISTED));
            }
            format!(
                "| {name} | {} | {} | {} | {} | {} | {} | {} | {} ({}) | {} |\n",
                r.runs,
                pct(r.successes, r.runs),
                r.runs_with_powered_collisions,
                stats2(&r.min_powered_obstacle_clearance_m),
                stats2(&r.min_powered_robot_separation_m),
                pct(r.faults_detected, r.faults_injected),
                stats3(&r.detection_latency_s, |s| [s.median, s.p95, s.max]),
                r.healthy_taken_out,
                r.runs_with_healthy_taken_out,
                if seeds.is_empty() {
                    "-".into()
                } else {
                    seeds.join(", ")
                }
            )
        };
        for f in &self.by_family {
            t += &row(&f.family, &f.report);
        }
        t += &row("**all**", self);
        t
    }
}
