//! `SHOAL_RUN` (`shoal.run_info_t`): what a run was started from, published by the runner at
//! t = 0 as the first message of every run log, so that the log alone rebuilds the run's
//! modules (`shoal replay --module`) or the whole run (`shoal replay --resim`).
//!
//! The scenario travels as TOML re-serialised from the parsed [`Scenario`] the runner used
//! (defaults filled in, comments dropped): [`scenario_of`] parses it back into an equal value.

use crate::Context;
use lcm_types::shoal::RunInfo;

use crate::scenario::setup;
use crate::scenario::Scenario;

/// Channel of the run information.
pub const RUN_CHANNEL: &str = lcm_types::channels::RUN.name();

/// The `SHOAL_RUN` message of a run of `s` (as the runner uses it: resolved for the seed, so
/// `s.seed == seed`) with `seed`.
///
/// A TOML integer is an i64: a seed above `i64::MAX` is written as `seed = 0` in the text and
/// travels in the message's `seed` field only ([`scenario_of`] puts it back).
pub fn message(s: &Scenario, seed: u64) -> crate::Result<RunInfo> {
    let mut s = s.clone();
    if i64::try_from(s.seed).is_err() {
        s.seed = 0;
    }
    let scenario_toml = toml::to_string(&s)
        .with_context(|| format!("writing scenario {} as TOML for {RUN_CHANNEL}", s.name))?;
    Ok(RunInfo {
        utime: 0,
        scenario_name: s.name.clone(),
        scenario_toml,
        // The seed's bits, reinterpreted (int64 on the wire), as in SHOAL_CLOCK.
        seed: seed as i64,
        dt_us: setup::dt_us(&s),
        shoal_version: env!("CARGO_PKG_VERSION").to_string(),
    })
}

/// The scenario a `SHOAL_RUN` message carries (parsed and validated), with the run's seed.
pub fn scenario_of(info: &RunInfo) -> crate::Result<Scenario> {
    let file = format!("{RUN_CHANNEL} scenario {}", info.scenario_name);
    let mut s = Scenario::from_toml_str(&file, &info.scenario_toml)?;
    s.seed = seed_of(info);
    Ok(s)
}

/// The run seed of a `SHOAL_RUN` message.
pub fn seed_of(info: &RunInfo) -> u64 {
    info.seed as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::Message;

    fn scenario_files() -> Vec<std::path::PathBuf> {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut files = Vec::new();
        for dir in ["scenarios", "scenarios/campaign", "tests/fixtures/replay"] {
            if let Ok(rd) = std::fs::read_dir(root.join(dir)) {
                files.extend(
                    rd.filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|p| p.extension().is_some_and(|x| x == "toml")),
                );
            }
        }
        files.sort();
        files
    }

    #[test]
    fn every_scenario_survives_the_trip_through_run_info() {
        let files = scenario_files();
        assert!(files.len() >= 4, "{files:?}");
        // As the runner uses them: fault draws resolved for the seed, which may not fit a TOML
        // integer.
        let scenarios = files.iter().flat_map(|f| {
            let s = Scenario::from_file(f).unwrap();
            [1, 7, u64::MAX - 3].map(|seed| (f.clone(), seed, s.for_seed(seed)))
        });
        for (f, seed, s) in scenarios {
            let msg = message(&s, seed).unwrap();
            let back = RunInfo::decode(&msg.encode().unwrap()).unwrap();
            assert_eq!(back, msg);
            assert_eq!(scenario_of(&back).unwrap(), s, "{}", f.display());
            assert_eq!(seed_of(&back), seed);
            assert_eq!(back.dt_us, setup::dt_us(&s));
            assert_eq!(back.scenario_name, s.name);
            // Serialising again gives the same text (a re-run logs the same SHOAL_RUN).
            assert_eq!(
                message(&scenario_of(&back).unwrap(), seed)
                    .unwrap()
                    .scenario_toml,
                msg.scenario_toml
            );
        }
    }

    #[test]
    fn a_damaged_scenario_text_is_a_clear_error() {
        let s = Scenario::from_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tank.toml"),
        )
        .unwrap();
        let mut msg = message(&s, 1).unwrap();
        msg.scenario_toml = msg.scenario_toml.replace("[world]", "[wrld]");
        let e = scenario_of(&msg).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "{} scenario tank",
                lcm_types::channels::RUN.name()
            )),
            "{e}"
        );
    }
}
