//! One module per verb of `umr`.
