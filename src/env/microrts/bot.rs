//! The engine's opponents (the bots gym-microrts ships) and the `opponents` list.

/// An opponent of the engine (the bots gym-microrts ships), by the name the CLI takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bot {
    CoacAI,
    Tiamat,
    MixedBot,
    WorkerRush,
    LightRush,
    RandomBiasedAI,
    RandomAI,
    NaiveMCTS,
    PassiveAI,
    Izanagi,
    Droplet,
    Mayari,
    GuidedRojoA3N,
    /// Not a bot: the policy plays both sides of the game (two envs, one per player).
    SelfPlay,
}

impl Bot {
    pub const ALL: [Bot; 13] = [
        Bot::CoacAI,
        Bot::Tiamat,
        Bot::MixedBot,
        Bot::WorkerRush,
        Bot::LightRush,
        Bot::RandomBiasedAI,
        Bot::RandomAI,
        Bot::NaiveMCTS,
        Bot::PassiveAI,
        Bot::Izanagi,
        Bot::Droplet,
        Bot::Mayari,
        Bot::GuidedRojoA3N,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Bot::CoacAI => "CoacAI",
            Bot::Tiamat => "Tiamat",
            Bot::MixedBot => "MixedBot",
            Bot::WorkerRush => "WorkerRush",
            Bot::LightRush => "LightRush",
            Bot::RandomBiasedAI => "RandomBiasedAI",
            Bot::RandomAI => "RandomAI",
            Bot::NaiveMCTS => "NaiveMCTS",
            Bot::PassiveAI => "PassiveAI",
            Bot::Izanagi => "Izanagi",
            Bot::Droplet => "Droplet",
            Bot::Mayari => "Mayari",
            Bot::GuidedRojoA3N => "GuidedRojoA3N",
            Bot::SelfPlay => "SelfPlay",
        }
    }

    /// The Java class (JNI form), as gym-microrts' `microrts_ai.py` names it.
    pub(super) fn class(self) -> &'static str {
        match self {
            Bot::CoacAI => "ai/coac/CoacAI",
            Bot::Tiamat => "ai/competition/tiamat/Tiamat",
            Bot::MixedBot => "ai/JZ/MixedBot",
            Bot::WorkerRush => "ai/abstraction/WorkerRush",
            Bot::LightRush => "ai/abstraction/LightRush",
            Bot::RandomBiasedAI => "ai/RandomBiasedAI",
            Bot::RandomAI => "ai/RandomBiasedSingleUnitAI",
            Bot::NaiveMCTS => "ai/mcts/naivemcts/NaiveMCTS",
            Bot::PassiveAI => "ai/PassiveAI",
            Bot::Izanagi => "ai/competition/IzanagiBot/Izanagi",
            Bot::Droplet => "GNS/Droplet",
            Bot::Mayari => "mayariBot/mayari",
            Bot::GuidedRojoA3N => "ai/competition/GRojoA3N/GuidedRojoA3N",
            Bot::SelfPlay => unreachable!("self-play games have no bot class"),
        }
    }

    /// Whether the bot is built with `new Bot()` (gym-microrts: RandomBiasedAI, RandomAI,
    /// PassiveAI) rather than `new Bot(utt)`.
    pub(super) fn no_arg(self) -> bool {
        matches!(self, Bot::RandomBiasedAI | Bot::RandomAI | Bot::PassiveAI)
    }
}

impl std::fmt::Display for Bot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Bot {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Bot::ALL
            .into_iter()
            .chain([Bot::SelfPlay])
            .find(|b| b.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown microRTS bot `{s}`; the bots are {}, or SelfPlay (the policy \
                     plays both sides)",
                    Bot::ALL.map(|b| b.name()).join(", ")
                )
            })
    }
}

/// Opponents per env from `Bot:count,Bot:count,...` (a bare `Bot` counts 1), in order:
/// `CoacAI:18,RandomBiasedAI:2` is 20 envs, the first 18 against CoacAI.
pub fn parse_opponents(s: &str) -> Result<Vec<Bot>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, count) = match part.split_once(':') {
            Some((n, c)) => (
                n.trim(),
                c.trim().parse::<usize>().map_err(|_| {
                    format!(
                        "opponents: `{part}` should be BOT:COUNT with a whole count, e.g. CoacAI:18"
                    )
                })?,
            ),
            None => (part, 1),
        };
        let bot: Bot = name.parse()?;
        out.extend(std::iter::repeat_n(bot, count));
    }
    if out.is_empty() {
        return Err("opponents: name at least one bot, e.g. `CoacAI:18,RandomBiasedAI:2`".into());
    }
    Ok(out)
}
