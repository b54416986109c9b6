//! Enums a user picks by name: a flag's value, a field of a config. Each lists its
//! variants once, with the name and the one-line help that the command line shows, so
//! that the library needs no command-line crate and the binary no copy of the enum.

/// An enum whose variants are chosen by name.
pub trait Choice: Copy + PartialEq + Send + Sync + 'static {
    /// Every variant, its name and its help, in the order help lists them.
    const CHOICES: &'static [(Self, &'static str, &'static str)];

    fn name(self) -> &'static str {
        Self::CHOICES.iter().find(|(v, ..)| *v == self).map_or("?", |(_, name, _)| name)
    }

    /// The variant called `name`, or an error that lists the names there are.
    fn parse(name: &str) -> Result<Self, String> {
        Self::CHOICES.iter().find(|(_, n, _)| *n == name).map(|(v, ..)| *v).ok_or_else(|| {
            let names: Vec<&str> = Self::CHOICES.iter().map(|(_, n, _)| *n).collect();
            format!("'{name}' is not one of {}", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::Choice;

    #[derive(Clone, Copy, PartialEq, Debug)]
    enum Side {
        Left,
        Right,
    }

    impl Choice for Side {
        const CHOICES: &'static [(Self, &'static str, &'static str)] =
            &[(Side::Left, "left", "The left side."), (Side::Right, "right", "The right side.")];
    }

    #[test]
    fn names_round_trip_and_an_unknown_name_lists_the_choices() {
        for &(v, name, _) in Side::CHOICES {
            assert_eq!(v.name(), name);
            assert_eq!(Side::parse(name), Ok(v));
        }
        assert_eq!(Side::parse("up"), Err("'up' is not one of left, right".to_string()));
    }
}
