//! The structure node's bus component: builds the model a configure request names.

use crate::config::StructureConfig;
use crate::linear::modal_model::{self, LinearModal};
use schemas::component::{Component, ComponentError, ComponentFactory};
use schemas::v1;

/// Model names this program runs.
pub const MODELS: [&str; 2] = [modal_model::MODEL, "strain-based"];

/// Factory of the structure node's models (role "structure").
pub struct Factory;

impl ComponentFactory for Factory {
    fn role(&self) -> &'static str {
        "structure"
    }

    fn models(&self) -> Vec<&'static str> {
        MODELS.to_vec()
    }

    fn configure(&self, req: &v1::ConfigureRequest) -> Result<Box<dyn Component>, ComponentError> {
        let cfg = StructureConfig::from_toml_str(&req.config_toml)
            .map_err(|e| ComponentError::Invalid(e.to_string()))?;
        let gravity = match req.gravity.as_slice() {
            [] => [0.0; 3],
            [x, y, z] => [*x, *y, *z],
            other => {
                return Err(ComponentError::Invalid(format!(
                    "gravity has {} components (need 3)",
                    other.len()
                )))
            }
        };
        match req.model.as_str() {
            modal_model::MODEL => Ok(Box::new(LinearModal::new(&cfg, gravity)?)),
            crate::strain::component::MODEL => Ok(Box::new(
                crate::strain::component::StrainComponent::new(&cfg, gravity, req.t0)?,
            )),
            other => Err(ComponentError::Invalid(format!(
                "unknown structure model '{other}' (this node runs: {})",
                MODELS.join(", ")
            ))),
        }
    }
}
