//! Frequency-domain fidelity of a tuning (Chapter 4, Section 7.1.3).
