//! Components the framework itself provides (registered under the plugin name `rlrt`):
//! the wrappers `ActionRepeat(n)`, `TimeLimit(n)`, `Grayscale()`, `Resize(h, w)`, `FrameStack(k)`
//! and `Encode("stage")`.

use rlrt_core::wrappers::{self, ObservationTransform, TransformObservation};
use rlrt_core::{BuildContext, Env, Registrar, Result, Validate, WrapperConfig};
use serde::{Deserialize, Serialize};

/// Registers the built-in components.
pub fn register(r: &mut Registrar<'_>) {
    r.wrapper::<ActionRepeat>(
        "ActionRepeat",
        "repeat each action n times, summing rewards",
    )
    .wrapper::<TimeLimit>("TimeLimit", "truncate episodes after n steps")
    .wrapper::<Grayscale>("Grayscale", "RGB [H, W, 3] to luminance [H, W]")
    .wrapper::<Resize>(
        "Resize",
        "resize images to (height, width) by area averaging",
    )
    .wrapper::<FrameStack>("FrameStack", "stack the last k observations into [k, ...]")
    .wrapper::<Encode>(
        "Encode",
        "encode observations with the abstraction fitted by a Fit stage",
    );
}

/// `Encode("stage")`: observations become latent vectors `Z(s)` of the abstraction that the named
/// `Fit` stage produced (the abstract agent's view of the env).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Encode(pub String);

impl Validate for Encode {
    fn stage_refs(&self) -> Vec<rlrt_core::StageRef> {
        vec![rlrt_core::StageRef::new(
            "Encode",
            &self.0,
            rlrt_core::StageKind::Fit,
        )]
    }
}

impl WrapperConfig for Encode {
    fn wrap(&self, env: Box<dyn Env>, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        let t = self.transform(ctx)?.expect("a transform");
        Ok(Box::new(TransformObservation::new(env, t)?))
    }
    fn transform(&self, ctx: &BuildContext<'_>) -> Result<Option<Box<dyn ObservationTransform>>> {
        let abstraction = ctx.artifacts.abstraction(&self.0)?;
        Ok(Some(Box::new(EncodeTransform { abstraction })))
    }
}

/// The transform behind [`Encode`]: one `encode` call per observation.
pub struct EncodeTransform {
    abstraction: Box<dyn rlrt_core::Abstraction>,
}

impl ObservationTransform for EncodeTransform {
    fn output_space(&self, input: &rlrt_core::Space) -> Result<rlrt_core::Space> {
        let want = self.abstraction.input_space();
        anyhow::ensure!(
            input.shape() == want.shape(),
            "Encode: the abstraction takes observations of shape {:?}, the env gives {:?} \
             (add e.g. Resize before Encode)",
            want.shape(),
            input.shape()
        );
        Ok(rlrt_core::Space::vector(&[self.abstraction.latent_dim()]))
    }
    fn reset(&mut self, obs: rlrt_core::Obs) -> Result<rlrt_core::Obs> {
        self.step(obs)
    }
    fn step(&mut self, obs: rlrt_core::Obs) -> Result<rlrt_core::Obs> {
        let z = self
            .abstraction
            .encode(std::slice::from_ref(&obs))?
            .pop()
            .unwrap_or_default();
        Ok(rlrt_core::Obs::f32(&[z.len()], z))
    }
}

/// `ActionRepeat(n)`: repeat each action `n` times.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ActionRepeat(pub usize);

impl Validate for ActionRepeat {
    fn validate(&self) -> std::result::Result<(), String> {
        (self.0 >= 1)
            .then_some(())
            .ok_or_else(|| "the repeat count must be at least 1".into())
    }
}

impl WrapperConfig for ActionRepeat {
    fn wrap(&self, env: Box<dyn Env>, _: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        Ok(Box::new(wrappers::ActionRepeat::new(env, self.0)?))
    }
}

/// `TimeLimit(n)`: truncate after `n` steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TimeLimit(pub usize);

impl Validate for TimeLimit {
    fn validate(&self) -> std::result::Result<(), String> {
        (self.0 >= 1)
            .then_some(())
            .ok_or_else(|| "the step limit must be at least 1".into())
    }
}

impl WrapperConfig for TimeLimit {
    fn wrap(&self, env: Box<dyn Env>, _: &BuildContext<'_>) -> Result<Box<dyn Env>> {
        Ok(Box::new(wrappers::TimeLimit::new(env, self.0)))
    }
}

/// Implements `WrapperConfig` for a config that is a pure observation transform.
macro_rules! transform_wrapper {
    ($config:ty, |$c:ident| $make:expr) => {
        impl WrapperConfig for $config {
            fn wrap(&self, env: Box<dyn Env>, ctx: &BuildContext<'_>) -> Result<Box<dyn Env>> {
                let t = self.transform(ctx)?.expect("a transform");
                Ok(Box::new(TransformObservation::new(env, t)?))
            }
            fn transform(
                &self,
                _: &BuildContext<'_>,
            ) -> Result<Option<Box<dyn ObservationTransform>>> {
                let $c = self;
                Ok(Some(Box::new($make)))
            }
        }
    };
}

/// `Grayscale()`: RGB to luminance.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grayscale {}

impl Validate for Grayscale {}
transform_wrapper!(Grayscale, |_c| wrappers::Grayscale);

/// `Resize(height, width)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Resize(pub usize, pub usize);

impl Validate for Resize {
    fn validate(&self) -> std::result::Result<(), String> {
        (self.0 > 0 && self.1 > 0)
            .then_some(())
            .ok_or_else(|| "height and width must be positive".into())
    }
}
transform_wrapper!(Resize, |c| wrappers::Resize::new(c.0, c.1)?);

/// `FrameStack(k)`: the last `k` observations.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrameStack(pub usize);

impl Validate for FrameStack {
    fn validate(&self) -> std::result::Result<(), String> {
        (self.0 >= 1)
            .then_some(())
            .ok_or_else(|| "k must be at least 1".into())
    }
}
transform_wrapper!(FrameStack, |c| wrappers::FrameStack::new(c.0)?);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ron_options;
    use rlrt_core::component::with_registry;
    use rlrt_core::{Component, Registry};

    #[derive(Debug, Serialize, Deserialize)]
    struct Views {
        view: Vec<Component<dyn WrapperConfig>>,
    }

    #[test]
    fn wrappers_parse_and_print_back() {
        let mut reg = Registry::new();
        register(&mut Registrar::new(
            &mut reg,
            "rlrt",
            tracing::Dispatch::none(),
        ));
        let text = "(view: [ActionRepeat(3), Grayscale(), Resize(64, 64), FrameStack(4)])";
        let v: Views = with_registry(&reg, || ron_options().from_str(text)).unwrap();
        assert_eq!(v.view.len(), 4);
        let back = ron::Options::default()
            .to_string_pretty(
                &v,
                ron::ser::PrettyConfig::new()
                    .extensions(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
                    .compact_arrays(true)
                    .struct_names(false),
            )
            .unwrap();
        println!("{back}");
        let again: Views = with_registry(&reg, || ron_options().from_str(&back)).unwrap();
        assert_eq!(again.view.len(), 4);
        let err = with_registry(&reg, || {
            ron_options().from_str::<Views>("(view: [Greyscale()])")
        })
        .unwrap_err();
        assert!(
            err.to_string().contains("did you mean `Grayscale`"),
            "{err}"
        );
    }
}
