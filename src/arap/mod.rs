//! As-rigid-as-possible keyframes (Igarashi et al. 2005) and in-betweens
//! (Alexa et al. 2000).
//!
//! OWNER: arap helper.
