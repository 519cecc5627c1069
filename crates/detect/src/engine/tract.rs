//! tract on the frozen TensorFlow graph, cut to its tensor core.

use std::path::Path;
use std::sync::Arc;

use skyfollow_task::detector::DetectError;
use tract_tensorflow::prelude::*;

use crate::config::GraphConfig;

pub struct Tract {
    plan: Arc<TypedRunnableModel>,
    shape: [usize; 4],
}

impl Tract {
    pub fn load(path: &Path, g: &GraphConfig) -> Result<Self, String> {
        let err = |e: TractError| format!("{e:#}");
        let plan = tract_tensorflow::tensorflow()
            .model_for_path(path)
            .map_err(err)?
            .with_input_names([g.input.as_str()])
            .map_err(err)?
            .with_input_fact(0, f32::fact([1, g.height, g.width, 3]).into())
            .map_err(err)?
            .with_outputs_by_name([g.box_encodings.as_str(), g.class_logits.as_str()])
            .map_err(err)?
            // Drops what no longer leads to the outputs (the image input and
            // the TensorArray/loop preprocessing above the cut), which tract
            // would otherwise try, and fail, to analyse.
            .into_compact()
            .map_err(err)?
            .into_optimized()
            .map_err(err)?
            .into_runnable()
            .map_err(err)?;
        Ok(Self {
            plan,
            shape: [1, g.height, g.width, 3],
        })
    }
}

impl super::Engine for Tract {
    fn infer(&mut self, input: &[f32]) -> Result<(Vec<f32>, Vec<f32>), DetectError> {
        let input = Tensor::from_shape(&self.shape, input)
            .map_err(|e| DetectError::Other(format!("ssdlite input: {e}")))?;
        let outputs = self
            .plan
            .run(tvec!(input.into()))
            .map_err(|e| DetectError::Other(format!("ssdlite: {e:#}")))?;
        let view = |i: usize| -> Result<Vec<f32>, DetectError> {
            let err = |e: TractError| DetectError::Other(format!("ssdlite output {i}: {e}"));
            Ok(outputs[i]
                .try_as_plain_ram()
                .map_err(err)?
                .as_slice::<f32>()
                .map_err(err)?
                .to_vec())
        };
        Ok((view(0)?, view(1)?))
    }
}
