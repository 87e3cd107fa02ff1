//! The finite-difference check both backbones' tests run on their backward passes.

use super::shapes::Shapes;

/// A finite-difference check of a backward pass, shared by both backbones' tests: `loss` is a
/// scalar function of the parameters and `grad` the analytic gradient at `params`. Returns, per
/// tensor of `shapes`, the relative error of the gradient as a vector,
/// ‖numeric − analytic‖ / max(‖numeric‖ + ‖analytic‖, 1): one entry at a time would drown the
/// small entries of a deep net in f32 rounding, while a wrong formula shows in the whole tensor.
pub fn fd_errors(
    params: &mut [f32],
    grad: &[f32],
    shapes: &Shapes,
    loss: &dyn Fn(&[f32]) -> f64,
) -> Vec<(String, f64)> {
    let eps = 3e-3f32;
    shapes
        .tensors
        .iter()
        .map(|t| {
            let (mut diff, mut norm_n, mut norm_a) = (0.0f64, 0.0f64, 0.0f64);
            for i in t.offset..t.offset + t.rows * t.cols {
                let orig = params[i];
                params[i] = orig + eps;
                let up = loss(params);
                params[i] = orig - eps;
                let down = loss(params);
                params[i] = orig;
                let numeric = (up - down) / (2.0 * eps as f64);
                let analytic = grad[i] as f64;
                diff += (numeric - analytic).powi(2);
                norm_n += numeric * numeric;
                norm_a += analytic * analytic;
            }
            // Below a norm of 1 the error is taken as absolute: f32 rounding leaves about 1e-2
            // of noise in every tensor's finite differences, whatever its size.
            let denom = (norm_n.sqrt() + norm_a.sqrt()).max(1.0);
            (t.name.clone(), diff.sqrt() / denom)
        })
        .collect()
}

/// The worst entry of [`fd_errors`].
pub fn worst(errors: &[(String, f64)]) -> (String, f64) {
    errors
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .cloned()
        .unwrap_or_default()
}
