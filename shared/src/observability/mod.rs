//! Observability matrix, its numerical nullspace and per-block identifiability.
