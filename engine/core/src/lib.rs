//! The interfaces between bumble's components, so each can be built and tested on its own:
//! the robot backend ([`robot`]), perception ([`perception`]) and VLM providers ([`vlm`]).
//!
//! Data flows one way: the backend produces observations, perception turns frames into
//! segments, the decision loop asks a provider and sends primitive calls back to the backend.

pub mod approach;
pub mod perception;
pub mod robot;
pub mod secrets;
pub mod vlm;

pub use perception::{Perception, PerceptionError, Segment, TextReader, TextReading};
pub use robot::{
    BackendError, ButtonAction, FailureKind, Frame, Judgement, Observation, Outcome, PrimitiveCall,
    RobotBackend, RobotState, Side, SuccessJudge, Target,
};
pub use vlm::{VlmError, VlmProvider, VlmRequest, VlmResponse};
