"""What a certifiable design tells the certificate: a typed, frozen description of its proof.

A design whose stability proof is a Lyapunov inequality of the form

.. code-block:: text

    V   = Σ_i c_i e_i²/2 + Σ_b V_b(x̂_b − x_b)                        (estimates, rate r_b)
    V̇  ≤ −Σ_i k_i c_i e_i² + [Σ_{i<n} c_i g_i e_i e_{i+1}] + Σ_i c_i δ_i(t)/k_si
          + Σ_{j<smooth} c_j |Θ̃_j| (|e_j| − e_j tanh(e_j/δ_j)) + (modification terms)

(RABC's (54), (57); CF-RABC's, ``docs/theory.md`` §6a) returns a :class:`CertificateSpec`
with its synthesis. It names the signal blocks and parameters that hold each piece, so that
:mod:`rabc.analysis.certificate` evaluates any such design without knowing its symbols: the
errors ``e`` of ``V``, the weights ``c``, the gains ``k``, whether the cross terms of
neighbouring steps are dominated (the gain condition (53)) or cancelled, the robust gains
``k_s`` and ``δ_i(t)`` (with its constants and an optional floor ``δ_min``), the estimates and
what each one estimates, the actuator output the design accounts for, and how the lumped
uncertainty of each step mixes the disturbances.

Examples
--------
>>> from rabc.study import example2
>>> spec = example2.rabc().synthesize(example2.system()).certificate
>>> spec.error, spec.cross, spec.mixing
('z', True, 'dalpha_dx')
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TRUTHS", "CertificateSpec", "FilterSpec"]

#: What an estimate may estimate: the plant's ``θ``, the bound ``Θ_i`` of the lumped
#: uncertainty (taken as its supremum along the run), the unknown dead-zone entries ``η``.
TRUTHS = ("theta", "bound", "deadzone")


@dataclass(frozen=True)
class FilterSpec:
    """The command filters and compensating signals of a command-filtered design, as its proof
    states them (Farrell et al. 2009): for each filtered step ``i``

    .. code-block:: text

        ẍ_{i+1,c} = −2ζ_i ω_i ẋ_{i+1,c} − ω_i² (x_{i+1,c} − α_i⁰)
        ξ̇_i = −k_i ξ_i + g_i ξ_{i+1} + g_i (x_{i+1,c} − α_i⁰)       (ξ_{m+1} = 0)

    and, with a last compensating signal (an actuator limit), ``ξ̇_n = −k_n ξ_n + g_n (û − u_d)``.

    Attributes
    ----------
    output, rate : str
        State blocks of ``x_{i+1,c}`` and ``ẋ_{i+1,c}`` (``n − 1`` entries).
    command : str
        Signal block of the filters' inputs ``α_i⁰`` (``n − 1`` entries).
    frequency, damping : str
        Parameters ``ω`` and ``ζ``.
    compensation : str
        State block of ``ξ`` (``n − 1`` entries, or ``n`` with a last one).
    gain : str
        Parameter of the compensating signals' gains ``k``.
    last : tuple of two str or None
        Signal blocks ``(û, u_d)`` driving ``ξ_n`` when there is one.
    """

    output: str
    rate: str
    command: str
    frequency: str
    damping: str
    compensation: str
    gain: str
    last: tuple[str, str] | None = None


@dataclass(frozen=True)
class CertificateSpec:
    """The pieces of a design's Lyapunov inequality, by the names of its blocks and parameters.

    Attributes
    ----------
    theorem : str
        What is certified, as a verdict names it (``"Theorem 1"``).
    error : str
        Signal block of the errors ``e_i`` of ``V`` (``n`` entries).
    weight, gain, robust_gain : str
        Parameters ``c``, ``k`` and ``k_s`` (``n`` entries each); ``Λ_ii = k_i c_i``.
    cross : bool
        ``True``: the cross terms ``c_i g_i e_i e_{i+1}`` stay in ``V̇`` and are dominated
        through the gain condition (53); ``False``: the design cancels them (``Λ`` diagonal).
    delta : str
        Signal block of ``δ_i(t)``.
    delta_params : tuple of three str
        Parameters ``(a3, a1, a2)`` of ``δ_i(t) − δ_min,i = a3 / (a1 t² + a2)`` (18).
    delta_floor : str or None
        Parameter ``δ_min`` (``None``: no floor, the paper's decaying ``δ``).
    bound_estimate : str
        Signal block of ``Θ̂_i``.
    bound_box : tuple of two str
        Parameters ``(Theta_min, Theta_max)``: the prior box of ``Θ`` (Assumption 3).
    theta_box : tuple of two str
        Parameters ``(theta_min, theta_max)``: the prior box of ``θ`` (Assumption 2).
    projection_order : int
        The ``K`` of the smooth projection of every projected estimate (§4), for the
        projection integrals of ``V``.
    smooth_steps : int
        Steps ``j < smooth_steps`` use the smooth law ``κ̇_j ∝ e_j tanh(e_j/δ_j)`` and leave the
        residual above.
    truths : tuple of (str, str)
        For each adaptation state block, what its estimate estimates (one of :data:`TRUTHS`),
        in state order. Other state blocks (filters, compensators) are not in ``V``.
    actuator : str
        Signal block of the actuator output the design accounts for (``u_d``): step n's
        lumped uncertainty carries ``g_n d_ω``, ``d_ω = u − actuator + θ̃_dᵀ ω̂``.
    deadzone_estimate, deadzone_regressor : str
        Signal blocks of ``η̂`` and of its regressor ``Aᵀ ω̂``.
    mixing : str or None
        Signal block of ``∂α_{i−1}/∂x_j`` (``j < i``, row by row): the lumped uncertainty of
        step i is ``d_i − Σ_j ∂α_{i−1}/∂x_j d_j`` (15). ``None``: ``Δ_i = d_i``.
    modification : tuple of three str or None
        Signal blocks ``(law, gain, bias)`` of a modified adaptation (the unmodified ``ξ̇₀``,
        the dead-band factor ``s`` and the rate ``b`` the bias compensation subtracts), read
        with the parameters ``leakage`` and ``adapt_nominal``.
    assumptions : tuple of str
        The assumptions of the inequality, in words (for reports).
    filters : FilterSpec or None
        The command filters and compensating signals, for their own identities (``None``: the
        design has none, or they are limited and obey no linear law).
    """

    theorem: str
    error: str
    weight: str
    gain: str
    robust_gain: str
    cross: bool
    delta: str
    delta_params: tuple[str, str, str]
    delta_floor: str | None
    bound_estimate: str
    bound_box: tuple[str, str]
    theta_box: tuple[str, str]
    projection_order: int
    smooth_steps: int
    truths: tuple[tuple[str, str], ...]
    actuator: str
    deadzone_estimate: str
    deadzone_regressor: str
    mixing: str | None = None
    modification: tuple[str, str, str] | None = None
    assumptions: tuple[str, ...] = ()
    filters: FilterSpec | None = None

    def __post_init__(self) -> None:
        bad = [kind for _, kind in self.truths if kind not in TRUTHS]
        if bad:
            raise ValueError(f"unknown truth {bad[0]!r}; one of {', '.join(TRUTHS)}")

    @property
    def adaptation_blocks(self) -> tuple[str, ...]:
        """The state blocks whose estimates enter ``V``, in state order."""
        return tuple(b for b, _ in self.truths)
