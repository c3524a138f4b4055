//! `dipolar-web`: the browser viewer's crate (wasm32).
//!
//! The viewer itself (wgpu on WebGPU, glTF bundles, share links) is issue 6. Until it
//! lands, this crate is the proof that the optics core and the code the viewer will
//! call build for `wasm32-unknown-unknown`; `cargo xtask test` builds it.

use dipolar_core::sog::{GaussianBasis, SogFit, fit_sum_of_gaussians};
use dipolar_core::{Medium, MediumError};

/// Sum-of-Gaussians weights for one channel, as the viewer's diffusion passes need them.
pub fn diffusion_weights(sigma_a: f64, sigma_s_prime: f64, eta: f64) -> Result<SogFit, MediumError> {
    let medium = Medium::from_coefficients(sigma_a, sigma_s_prime, eta)?;
    Ok(fit_sum_of_gaussians(&medium, &GaussianBasis::skin()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_conserve_skin_reflectance() {
        let fit = diffusion_weights(0.032, 0.74, 1.3).unwrap();
        let rd = Medium::from_coefficients(0.032, 0.74, 1.3).unwrap().rd();
        assert!((fit.weights.iter().sum::<f64>() - rd).abs() < 0.01 * rd);
        assert!(diffusion_weights(f64::NAN, 1.0, 1.3).is_err());
    }
}
