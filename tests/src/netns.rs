//! Private network namespaces for udpm tests (owned by the bus task).
