//! `posefix verify`: whether an output is complete, by the one definition
//! ([`posefix::io::complete`]); the message count from the flag or the run's summary.

use super::Outcome;
use crate::cli::VerifyArgs;
use anyhow::{anyhow, Context, Result};
use posefix::io::complete::{check_output, messages_written};

pub fn verify(args: VerifyArgs) -> Result<Outcome> {
    let messages = match (args.messages, &args.summary) {
        (Some(n), _) => n,
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read the summary {}", path.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("the summary {} does not parse", path.display()))?;
            messages_written(&v).ok_or_else(|| {
                anyhow!(
                    "the summary {} has no messages_written (a number)",
                    path.display()
                )
            })?
        }
        (None, None) => unreachable!("clap requires --summary or --messages"),
    };
    check_output(&args.output, messages)?;
    Ok(Outcome::Ok)
}
