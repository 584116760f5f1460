//! `shoal replay`: [`modules`] feeds one module (planner or formation) the messages of a log
//! and compares what it publishes with what the log says it published; [`resim`] re-runs the
//! whole mission from the log's scenario and seed and compares the logs; [`report`] writes the
//! difference; [`signed_log`] makes logs recorded from a signed bus replayable.

pub mod modules;
pub mod report;
pub mod resim;
pub mod signed_log;
