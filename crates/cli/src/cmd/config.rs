//! `skyfollow config`: the documented defaults.

use clap::Args;

/// Options of `skyfollow config`.
#[derive(Args)]
pub struct ConfigArgs {
    /// Print every setting with its default and meaning (a valid config file).
    #[arg(long)]
    pub print_defaults: bool,
}

/// Prints `configs/defaults.toml` (embedded in the binary) with
/// `--print-defaults`.
pub fn run(a: ConfigArgs) -> anyhow::Result<()> {
    if !a.print_defaults {
        anyhow::bail!("nothing to do: try `skyfollow config --print-defaults`");
    }
    print!("{}", skyfollow_train::config::DEFAULTS_TOML);
    Ok(())
}
