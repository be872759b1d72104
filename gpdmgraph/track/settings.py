"""The settings a tracking run is made with (``FilterSettings``), saved in its run file.

Each field's docstring says what it does and, where it was measured, why its default is what
it is. ``from_dict`` reads the settings of run files written by earlier versions as what those
runs did, not as today's defaults.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from gpdmgraph.vision.likelihood import LikelihoodSettings
from gpdmgraph.vision.observe import ObserveSettings


@dataclass(frozen=True)
class FilterSettings:
    """Everything that shapes a tracking run; saved in the run file."""

    particles: int = 1000
    """P, the number of particles (the same for every method)."""
    ground_noise_mm: float = 15.0
    """Standard deviation (mm) of the per-frame Gaussian diffusion of each particle's ground
    position (x and z), on top of the move by the decoded velocity."""
    heading_noise_rad: float = 0.01
    """Standard deviation (rad) of the per-frame diffusion of each particle's heading."""
    relocate_share: float = 0.2
    """Share of the particles that are relocated each frame: their pose and root searched for
    again in the frame just seen (``relocate_search``), or with no search their root alone
    re-proposed (the heading turned by an angle drawn uniformly within
    ``relocate_heading_rad``, the whole circle, the ground shifted by ``relocate_ground_mm``).
    So a body whose turn the model cannot decode (gesture v2's spin, whose poses lie 50-120 mm
    from every training pose) is found again once its poses are back in the model, instead of
    being lost for good at a wrong heading. 0 turns it off. With ``relocate_adaptive`` this is
    the largest share, reached only while the body looks lost. 0.2 with the search; the root
    alone was relocated with 0.05 before the search existed."""
    relocate_adaptive: bool = True
    """Relocate only while the particles' mean likelihood falls short of its recent best, as
    augmented Monte Carlo localisation does (Thrun, Burgard and Fox, Probabilistic Robotics,
    section 8.3.5): the share is ``relocate_share * max(0, 1 - w_fast / w_slow * e^margin)``,
    with ``w_fast`` and ``w_slow`` running averages of the mean likelihood over about 2 and 20
    frames and ``margin`` = ``relocate_margin``. A body that is tracked well keeps its particles
    (a constant share put a second cluster along the line of sight on jogging); False relocates
    ``relocate_share`` every frame."""
    relocate_margin: float = 2.0
    """Log-likelihood units by which the fast average must fall below the slow one before any
    particle is relocated (frame-to-frame swings of a tracked body are about 1)."""
    relocate_search: int = 2000
    """When above 0, a relocated particle's pose is searched for as well as its root: this many
    candidates (training frames of every space drawn at random, each at a heading turned
    within ``relocate_heading_rad`` of the estimate's and on the ground within
    ``relocate_ground_mm`` of it) are scored by the likelihood of the frame just observed, and
    each relocated particle takes one of them, drawn by that likelihood, before moving on with
    the dynamics (a data-driven proposal while lost, as in a kidnapped robot's recovery). A
    body lost by the particles is lost in pose as well as in root (after gesture's spin, at
    poses of another phase and headings 2-3 rad off), and a root re-proposed for a pose that
    is wrong finds no fit. 0: a relocated particle keeps its own pose and only its root is
    re-proposed (the filter before 2026-12-25). Walking and jogging are never found lost, so
    they track as without it, to the bit; on gesture it is the largest change measured
    (README, Tracking). A lost frame scores ``relocate_search`` poses more."""
    relocate_heading_rad: float = np.pi
    """Half-width (rad) of the uniform turn of a relocated particle's heading."""
    relocate_ground_mm: float = 200.0
    """Standard deviation (mm) of the ground shift (x and z) of a relocated particle. With the
    heading only (0) gesture v2 was found again later (paired on Table 3's cells: graph 277 mm
    against 209 with 200 mm, switching 310 against 171)."""
    speed_noise: float = 0.01
    """Per-frame standard deviation of the random walk of each particle's log speed scale.
    The root moves by the decoded ground velocity times the particle's speed scale: a model
    learnt from faster or slower walks than the video's decodes the wrong speed, and in a
    monocular view the error would pile up in depth. 0 keeps every scale at its start."""
    init_speed_spread: float = 0.2
    """Standard deviation of the initial particles' log speed scales (around scale 1)."""
    speed_reversion: float = 0.0
    """Per-frame share by which each particle's log speed scale returns towards 0 (scale 1)
    before its random step: an AR(1) walk whose scales forget old evidence in about
    1 / ``speed_reversion`` frames and spread at most ``speed_noise / sqrt(2 speed_reversion)``
    about 1 once the initial spread is forgotten. 0 (the default) is the plain random walk,
    which resampling carries away where the likelihood hardly sees the speed: on jogging the
    scales fell to 0.70-0.80 while the decoded speed was within 10 % of the truth's, leaving
    the runner, running away from the camera, 150-320 mm behind in depth (every failed run of
    Table 3). 0.01 fixes that (jogging, paired: graph -5.3 mm, one GPDM -4.5, no failed run)
    but costs the switching GPDM 23 mm on gesture, whose decoded velocities are wrong and gain
    from slowed scales, and one GPDM 2.4 mm across takes, whose walker is 30 % slower than
    the model's: set it when the model was learnt from the person's own speed
    (``benchmarks/jogging_diagnostics.py``; README, Table 3)."""
    calibrate_height: bool = True
    """Shift every decoded pose's root height so that at the first frame the model's lowest
    ankle is as high as the initial pose's: the model's floor level comes from its training
    trials, and feet that float above the video's floor pull the body towards the camera."""
    init_ground_noise_mm: float = 15.0
    """Standard deviation (mm) of the initial particles' ground positions around the start."""
    init_heading_noise_rad: float = 0.03
    """Standard deviation (rad) of the initial particles' headings around the start."""
    likelihood_scale: float = 0.5
    """Multiplies the log-likelihood while the body looks tracked (an inverse temperature:
    below 1 flattens the weights and keeps more particles alive: measured, it is their roots
    that gain, not the spaces). The outline likelihood counts many pixels as independent and is
    over-confident; see ``lost_likelihood_scale`` for the frames where it should not be
    flattened. 0.5 against the paper's 1 (paired on Table 3's cells, README, Tracking): every
    method better on walking and jogging (the graph by 2.2 and 6.0 mm), gesture within the
    spread (every interval crosses 0), and the switching GPDM worse across takes."""
    lost_likelihood_scale: float = 1.0
    """Multiplies the log-likelihood in a frame that follows one where the body looked lost
    (the relocation's share above 0, see ``relocate_adaptive``): a search needs the sharp
    likelihood, so that a relocated particle that fits takes the weight at once. The detector
    reads the likelihood as weighed: while tempered its margin counts tempered units, and once
    a search has begun the sharper likelihood holds the fast average down, so the search goes
    on until the slow average has caught up (about 20 frames). Measured against a detector
    that reads the untempered likelihood (README, Tracking), this one tracked gesture better
    for all three methods."""
    annealing_layers: int = 1
    """Likelihood layers per frame (1 = plain filter). With L > 1 the first L - 1 layers weight
    by the likelihood raised to ``annealing_rate ** (L - 1 - l)``, resample, and jitter."""
    annealing_rate: float = 0.5
    """Exponent base of the annealing schedule (0 < rate < 1)."""
    annealing_latent_noise: float = 0.02
    """Standard deviation of the latent jitter between annealing layers (latent units)."""
    annealing_ground_noise_mm: float = 5.0
    """Standard deviation (mm) of the ground jitter between annealing layers."""
    mixture_resampling: bool = False
    """Treat each latent space as a component of a mixture (Vermaak, Doucet and Perez 2003,
    "Maintaining multi-modality through mixture tracking"): resample within each space
    separately, and carry each space's mixture weight (the sum of its particles' weights) on
    its new particles' weights, so that one space's lucky frame does not empty the others and
    a space that fits better later can take the weight back. Off (the default) resamples all
    particles together, systematically, as before. A model with one space is tracked as
    without it (to the bit). Paired on Table 3's saved cells (10 cells x 2 filter seeds, this
    minus off; ``benchmarks/mixture_compare.py``): graph walking -1.1 mm [-2.0, -0.2], jogging
    -2.9 [-6.1, +0.2], gesture -3.8 [-19.6, +11.2]; but switching walking +0.4 [-0.4, +1.1],
    jogging +6.9 [+0.4, +14.9] (failed 1 -> 7 of 20), gesture +29.6 [-0.8, +61.2]: the
    switching GPDM's uniform jumps, not the likelihood, then set its spaces' counts, and its
    particles spread over every space. So it stays off."""
    mixture_floor: float = 0.0
    """With ``mixture_resampling``: 0 keeps each space's particle count (only jumps move
    particles between spaces); > 0 gives each space particles in proportion to its mixture
    weight, but at least this share of ``particles`` to every plausible space (see
    ``mixture_within``), the weights correcting for the extra particles. 0.05, paired as
    above: graph walking -1.0 [-1.9, -0.2], jogging +0.1 [-3.7, +4.7], gesture +5.0 [-15.9,
    +26.4]; switching -0.1 [-0.7, +0.5], +0.9 [-2.9, +4.6], -1.2 [-41.4, +38.9]."""
    mixture_within: float = 0.0
    """With ``mixture_floor`` > 0: only spaces whose best particle's log-likelihood this frame
    is within this many log units of the best particle's get the floor; 0 gives it to every
    space that has particles. 5 with a floor of 0.05: jogging graph +2.3 [-2.0, +7.4]
    against off."""
    mixture_switch: float = 0.0
    """With ``mixture_resampling``: the share of every space's mixture weight that is spread
    evenly over the spaces with particles at each resampling, a Markov switch on the mixture
    label (as an interacting multiple model filter's), so that a space's weight never falls
    below ``mixture_switch / K`` before the frame's likelihood: a space that lost for many
    frames takes the weight back within a few frames once it fits better (by the product of
    the per-frame likelihoods alone, jogging's take 015 kept 0.000-0.003 of the weight in
    frames 55-69 while its particles fit frames 58-63 best). 0 carries the weights as they
    are. 0.05 with the counts kept (``benchmarks/mixture_shares.py``): in jogging's first
    flight 015 takes 0.25-0.55 of the weight at frames 60-64 and frames 55-69 cost 57.9 mm
    (off 67.1, one GPDM 51.8; better in 10 of 10 cells), but the whole run only -2.7 [-5.5,
    +0.2] (graph) and +5.2 [+0.6, +10.1] (switching, failed 1 -> 8 of 20). 0.05 with
    ``mixture_floor=0.02``: graph walking -1.9 [-2.9, -0.8], jogging -2.4 [-5.9, +0.8],
    gesture -55.0 [-83.8, -28.1]; switching walking -0.9 [-1.6, -0.1], gesture -36.5 [-61.9,
    -16.8], but jogging +5.3 [+0.1, +11.1] (failed 1 -> 5 of 20); the table is in
    ``benchmarks/mixture_compare.py``."""
    likelihood: LikelihoodSettings = field(default_factory=LikelihoodSettings)
    """Weights and sample counts of the edge + silhouette likelihood."""
    observe: ObserveSettings = field(default_factory=ObserveSettings)
    """Background subtraction and edge extraction of each frame."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (nested settings as dicts)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FilterSettings:
        """The inverse of :meth:`to_dict`; unknown keys are ignored, missing ones default."""
        own = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in own}
        # Runs written before relocation existed were tracked without it, and the first runs
        # with it relocated a constant share: read them as what they did, not as today's
        # defaults.
        values.setdefault("relocate_share", 0.0)
        values.setdefault("relocate_adaptive", False)
        # Runs written before the search relocated the root alone.
        values.setdefault("relocate_search", 0)
        # Runs written before tempering was a default weighed by the untempered likelihood.
        values.setdefault("likelihood_scale", 1.0)
        for key, kind in (("likelihood", LikelihoodSettings), ("observe", ObserveSettings)):
            if isinstance(values.get(key), dict):
                known = {f.name for f in fields(kind)}
                values[key] = kind(**{k: v for k, v in values[key].items() if k in known})
        return cls(**values)
