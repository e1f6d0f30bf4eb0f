//! Image-parameter collision decision of seed 001 (issue 3).
