//! (filled by the VAE work)
