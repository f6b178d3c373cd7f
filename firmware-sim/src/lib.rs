//! Plants and the software-in-the-loop harness. Not yet built: see the open issues for
//! the plants and the SIL harness, which will run [`taac_infer::Decider`] exactly as a
//! target does.
