"""Which world a simulated echo comes from (issue 18): ``physical`` (the default) or ``model``.

- ``physical``: echoes computed from acoustics (:mod:`thesis_lib.sonar.physics`): a piston
  transducer, spreading and air absorption, image sources, rough facets, edge diffraction
  and the 6500 module's receiver. The mappers do not know this world; they use the model
  ``thesis fit-sensor`` fitted to its calibration session.
- ``model``: echoes drawn from chapter 8's own models (:mod:`thesis_lib.sonar.simulate`),
  with a true sensor model (default: the thesis's published values) and a cylinder model.
  A mapper using the same model family is then scored on data from its own likelihood,
  which favours it; the project keeps this world to measure how much
  (``reports/world_comparison.md``).

A :class:`World` makes a room's sonar (``ping(sensor_poses, rng) -> ranges``) and the trace
header's keys that record the world (``docs/formats.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

from thesis_lib.errors import InputError, UsageError

WORLDS = ("physical", "model")
DEFAULT_WORLD = "physical"
CAN_MODELS = ("surface", "knife-edge")


@dataclass(frozen=True)
class World:
    """One simulated world.

    Parameters
    ----------
    name : ``"physical"`` or ``"model"``.
    physics : :class:`thesis_lib.sonar.physics.PhysicsParams`, optional
        The physical world's transducer, air and receiver (default: ``physics.PHYSICAL``).
        Only for the physical world.
    model : :class:`thesis_lib.sonar.model.SensorModel`, optional
        The model world's true sensor (default: the thesis's published values). Only for
        the model world.
    can_model : ``"surface"`` (a convex mirror) or ``"knife-edge"`` (9.6.3), the model
        world's cylinders. The physical world computes its cylinders' echoes.
    """

    name: str = DEFAULT_WORLD
    physics: object | None = None
    model: object | None = None
    can_model: str = "surface"

    def __post_init__(self):
        if self.name not in WORLDS:
            raise InputError(f"unknown world {self.name!r} (one of {', '.join(WORLDS)})",
                             field="world")
        if self.can_model not in CAN_MODELS:
            raise InputError(f"unknown can model {self.can_model!r}", field="can_model")
        if self.name == "physical":
            if self.model is not None:
                raise InputError("a sensor model sets the model world's sensor; the "
                                 "physical world takes physics parameters", field="model")
            if self.can_model != "surface":
                raise InputError("the can model is the model world's; the physical world "
                                 "computes its cylinders' echoes", field="can_model")
        elif self.physics is not None:
            raise InputError("physics parameters need the physical world", field="physics")

    @property
    def physical(self) -> bool:
        """Whether this is the physical world.

        Returns
        -------
        bool
        """
        return self.name == "physical"

    def physics_params(self):
        """The physical world's parameters (``physics.PHYSICAL`` unless given).

        Returns
        -------
        PhysicsParams
        """
        from thesis_lib.sonar.physics import PHYSICAL

        return self.physics if self.physics is not None else PHYSICAL

    def sonar(self, env):
        """The sonar of ``env`` in this world: an object with ``ping(poses, rng)``.

        Parameters
        ----------
        env : Environment
            The room.

        Returns
        -------
        PhysicalSonar or Sonar
            ``ping(sensor_poses, rng)`` gives ranges (m) for ``(N, 3)`` sensor poses
            ``[x, y, beam heading]`` (m, rad, room frame).
        """
        if self.physical:
            from thesis_lib.sonar.physics import PhysicalSonar

            return PhysicalSonar(env, self.physics_params())
        from thesis_lib.sonar.simulate import SimulatorParams, Sonar

        return Sonar(env, model=self.model, params=SimulatorParams(can_model=self.can_model))

    def header(self) -> dict:
        """The trace header's keys recording this world (``docs/formats.md``). A model-world
        trace with surface cylinders records none (its bytes are those of the first
        format); knife-edge cylinders add ``can_model``.

        Returns
        -------
        dict
        """
        if self.physical:
            from thesis_lib.sonar.physics import header_fields

            return header_fields(self.physics_params())
        return {"can_model": self.can_model} if self.can_model != "surface" else {}

    def label(self) -> str:
        """A short label for figures and tables, e.g. ``physical world``.

        Returns
        -------
        str
        """
        return f"{self.name} world"


PHYSICAL_WORLD = World("physical")
MODEL_WORLD = World("model")


def world_from(name: str = DEFAULT_WORLD, sonar: str | None = None, model_path=None,
               can_model: str = "surface") -> World:
    """A :class:`World` from command-line values: ``--world``, ``--sonar KEY=VALUE,...``
    (physical only), ``--model FILE`` and ``--can-model`` (model only); a UsageError
    naming the option that does not fit the world.

    Parameters
    ----------
    name : str
        ``physical`` or ``model``.
    sonar : str, optional
        ``KEY=VALUE,...`` overrides of the physics parameters (:func:`physics.parse_sonar`).
    model_path : str or Path, optional
        A sensor model file for the model world.
    can_model : str
        ``surface`` or ``knife-edge``.

    Returns
    -------
    World

    Raises
    ------
    UsageError
        If an option does not fit the world.
    InputError
        If ``sonar`` or the model file is invalid, or ``name`` or ``can_model`` is unknown.
    """
    if sonar is not None and name != "physical":
        raise UsageError("--sonar needs --world physical", field="--sonar")
    if model_path is not None and name != "model":
        raise UsageError("--model sets the model world's sensor: add --world model (the "
                         "physical world takes --sonar)", field="--model")
    if can_model != "surface" and name != "model":
        raise UsageError("--can-model is the model world's: add --world model (the "
                         "physical world computes its cylinders' echoes)",
                         field="--can-model")
    physics = model = None
    if sonar is not None:
        from thesis_lib.sonar.physics import parse_sonar

        physics = parse_sonar(sonar)
    if model_path is not None:
        from thesis_lib.sonar.model import load_model

        model = load_model(model_path)
    return World(name, physics=physics, model=model, can_model=can_model)
