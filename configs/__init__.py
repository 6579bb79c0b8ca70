"""The training configurations shipped with ninepool: the YAML files of this folder, installed
with the package, so that ``ninepool train --config cpu`` works from any folder
(``learn.config.shipped`` lists them, ``learn.config.find`` resolves a name)."""
