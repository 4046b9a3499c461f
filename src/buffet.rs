//! The stall-buffet generator of Section 7.1.2 and Appendix B.
