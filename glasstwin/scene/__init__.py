"""From a recipe to a MuJoCo scene: where everything stands (:mod:`.geometry`, SI units), the MJCF
(:mod:`.compiler`) and offscreen pictures (:mod:`.render`)."""
