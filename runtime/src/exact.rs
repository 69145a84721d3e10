//! The exact reference: placeholder, being written.
