//! Env wrappers that compose like Gymnasium's: action repeat, time limit, and observation
//! transforms (grayscale, resize, frame stack) that can also be used on their own as a "view".

mod action_repeat;
mod frame_stack;
mod grayscale;
mod resize;
mod time_limit;
mod transform;

pub use action_repeat::ActionRepeat;
pub use frame_stack::FrameStack;
pub use grayscale::Grayscale;
pub use resize::Resize;
pub use time_limit::TimeLimit;
pub use transform::{ObservationTransform, TransformObservation};
