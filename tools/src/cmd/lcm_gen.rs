//! `shoal lcm-gen`: generate Rust code for users' own LCM schemas.

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("lcm-gen is being built")
}
