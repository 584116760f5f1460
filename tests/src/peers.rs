//! Locating the real interop peers: lcm-gen, the Python venv, gcc, java (owned by the interop task).
