//! The generic evaluator: placeholder, being written.
