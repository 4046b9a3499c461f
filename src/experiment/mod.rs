//! Paired-comparison experiments of Chapter 7: plans, verdicts and the Section 7.2 analysis.
