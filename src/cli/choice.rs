//! A clap value parser for any library [`Choice`]: the flag takes the variants' names and
//! `--help` lists them with their help, as `ValueEnum` would.

use clap::builder::{PossibleValue, TypedValueParser};
use lifters::choice::Choice;
use std::marker::PhantomData;

#[derive(Clone)]
pub struct ChoiceParser<T>(PhantomData<T>);

/// The value parser of a flag whose value is a `T`.
pub fn choice<T: Choice>() -> ChoiceParser<T> {
    ChoiceParser(PhantomData)
}

impl<T: Choice> TypedValueParser for ChoiceParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<T, clap::Error> {
        // clap's own parser gives the error users know ("invalid value … [possible values: …]").
        let names = T::CHOICES.iter().map(|(_, name, _)| *name);
        let name = clap::builder::PossibleValuesParser::new(names).parse_ref(cmd, arg, value)?;
        T::parse(&name).map_err(|_| clap::Error::new(clap::error::ErrorKind::InvalidValue).with_cmd(cmd))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(T::CHOICES.iter().map(|(_, name, help)| PossibleValue::new(*name).help(*help))))
    }
}
