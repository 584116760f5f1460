//! Measuring a run from its messages, as any bus subscriber could: [`analysis`] holds the
//! [`analysis::Recorder`] (fed every message with its sim time) and [`intake`] the rules it
//! applies before believing one; [`summary`] and [`report`] what `summary.json` says;
//! [`recovery`] and [`safety_measures`] the fault-recovery and clearance metrics;
//! [`counters`] what every module counted and rejected (`counters.json`).

pub mod analysis;
pub mod counters;
pub mod intake;
pub mod recovery;
pub mod report;
pub mod safety_measures;
pub mod summary;
