//! V/triangle and line formations with leader fault detection
