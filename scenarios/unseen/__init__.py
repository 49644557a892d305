"""The unseen-map suite: hand-made maps whose shapes the `train` generator does not produce, and the
generated set (`generated.toml`, played on the frozen seed range `marl_nav.evaluation.UNSEEN_SEED_BASE + i`).

`marl-nav compare --suite unseen` evaluates them all; `marl-nav scenarios list` shows them as
`unseen/<name>`, the name to load them by (`marl_nav.load_scenario("unseen/pocket")`).
"""
