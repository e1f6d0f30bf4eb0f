//! (detection stage: implemented in the detection work, issue 2)
