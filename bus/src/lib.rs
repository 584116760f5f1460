//! bindgen bindings over liblcm, typed pub/sub and LCM event logs
