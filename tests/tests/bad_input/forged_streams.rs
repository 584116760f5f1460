//! With a team key (`shoal run --auth-key`), `--inject` traffic is external: 30 s of forged
//! setpoints (4 m off the real ones), goals (4 m off) and obstacle reports (new obstacles next
//! to real ones), unsigned and signed with another key, are all dropped and counted, and the
//! mission succeeds. A correctly signed packet gets through once; the same packet again is a
//! replay.

use std::os::unix::fs::PermissionsExt;

use bus::auth::{AuthKey, Signer};
use lcm_types::channels::GOAL;
use shoal_tests::forge::forged_copy;

use super::{baseline, fixture, run_mission_with, run_scenario_with, scenario};

const FROM_US: i64 = 20_000_000;
const TO_US: i64 = 50_000_000;
const TEAM_KEY: &[u8] = b"the team's key for this test, 0123456789";

#[test]
fn with_a_key_forged_streams_are_dropped_and_the_mission_succeeds() {
    let base = baseline();
    let log = base.log();
    let mut forger = Signer::new(
        AuthKey::from_bytes(b"not the team key, 0123456789").unwrap(),
        9,
    );
    let mut team = Signer::new(AuthKey::from_bytes(TEAM_KEY).unwrap(), 9);
    let mut events = Vec::new();
    let mut forged = 0u64;
    for e in log
        .iter()
        .filter(|e| e.utime >= FROM_US && e.utime <= TO_US)
    {
        if let Some(bytes) = forged_copy(&e.channel, &e.data) {
            events.push((e.utime, e.channel.clone(), bytes.clone()));
            let t = u64::try_from(e.utime).unwrap();
            events.push((
                e.utime,
                e.channel.clone(),
                forger.sign(&e.channel, &bytes, t),
            ));
            forged += 1;
        }
    }
    assert!(forged > 500, "only {forged} forged messages");
    // The real goal, correctly signed: taken (it changes nothing); then replayed.
    let goal = log
        .iter()
        .rfind(|e| e.channel == GOAL.name() && e.utime <= TO_US)
        .unwrap();
    let signed = team.sign(GOAL.name(), &goal.data, 1);
    events.push((TO_US + 1, GOAL.name().into(), signed.clone()));
    events.push((TO_US + 2, GOAL.name().into(), signed));

    let dir = tempfile::tempdir().unwrap();
    let inject = dir.path().join("forged.lcmlog");
    std::fs::write(&inject, fixture::lcmlog_bytes(&events)).unwrap();
    let key = dir.path().join("team.key");
    std::fs::write(&key, TEAM_KEY).unwrap();
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();

    let run = run_mission_with(Some(&inject), &["--auth-key", key.to_str().unwrap()]);
    run.assert_success("run with forged streams and a key");
    let rejected = &run.counters["inject_rejected"];
    assert_eq!(rejected["unsigned"], forged, "{rejected}");
    assert_eq!(rejected["bad_signature"], forged, "{rejected}");
    assert_eq!(rejected["replayed"], 1, "{rejected}");
    assert_eq!(run.counters["injected"], 1);
    // Nothing forged reached a module: no module counted anything unusual.
    let errors: Vec<_> = run.errors().into_iter().filter(|(_, v)| *v != 0).collect();
    assert!(errors.is_empty(), "{errors:?}");
}

#[test]
fn a_scenario_key_guards_the_run_like_auth_key() {
    let base = baseline();
    let mut events = Vec::new();
    for e in base
        .log()
        .iter()
        .filter(|e| e.utime >= FROM_US && e.utime <= TO_US)
    {
        if let Some(bytes) = forged_copy(&e.channel, &e.data) {
            events.push((e.utime, e.channel.clone(), bytes));
        }
    }
    let forged = events.len() as u64;
    assert!(forged > 500, "only {forged} forged messages");
    let dir = tempfile::tempdir().unwrap();
    let inject = dir.path().join("forged.lcmlog");
    std::fs::write(&inject, fixture::lcmlog_bytes(&events)).unwrap();
    // The key beside the scenario, named relative to it.
    let keys = dir.path().join("keys");
    std::fs::create_dir(&keys).unwrap();
    let key = keys.join("team.key");
    std::fs::write(&key, TEAM_KEY).unwrap();
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    let text = std::fs::read_to_string(scenario()).unwrap();
    let keyed = dir.path().join("keyed.toml");
    std::fs::write(
        &keyed,
        format!("{text}\n[security]\nauth_key_file = \"keys/team.key\"\n"),
    )
    .unwrap();

    let run = run_scenario_with(&keyed, Some(&inject), &[]);
    run.assert_success("keyed scenario with forged streams");
    assert_eq!(run.counters["inject_rejected"]["unsigned"], forged);
    assert_eq!(run.counters["injected"], 0);
    let errors: Vec<_> = run.errors().into_iter().filter(|(_, v)| *v != 0).collect();
    assert!(errors.is_empty(), "{errors:?}");
    // The log's SHOAL_RUN names the key file, so the re-run filters the injection the same
    // way without being told.
    let log = run.dir.path().join("run.lcmlog");
    let out = super::shoal(&[
        "replay",
        log.to_str().unwrap(),
        "--resim",
        "--inject",
        inject.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.starts_with("identical:"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // A key file others may read is refused with its path, before anything runs.
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
    let out = super::shoal(&[
        "run",
        keyed.to_str().unwrap(),
        "--out",
        dir.path().join("refused").to_str().unwrap(),
        "--no-plot",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("team.key"), "{stderr}");
}
