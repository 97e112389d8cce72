"""The Butcher tableau of Dormand-Prince 8(5,3), as scipy's ``scipy.integrate.DOP853`` holds it.

Written out (``repr`` of each float, which reads back bit for bit) so that loading the compiled
integrator does not import scipy.integrate, which takes about a third of a second;
``tests/core/test_integrator_tableau.py`` checks that every entry equals scipy's exactly, and
that the method's order conditions hold. Copied from scipy 1.17.1.
"""
import numpy as np

N_STAGES = 12

A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0],
    [0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0],
    [-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0],
    [2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0],
])

B = np.array([0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259])

C = np.array([0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0])

E3 = np.array([-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0])

E5 = np.array([0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0])

D = np.array([
    [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894],
    [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408],
    [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279],
    [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564],
])

A_EXTRA = np.array([
    [0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0],
    [0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0],
    [-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0],
])

C_EXTRA = np.array([0.1, 0.2, 0.7777777777777778])


def stage_source() -> str:
    """The text of ``_stages.py``: the sums of the step written out term by term.

    Each sum ``sum_j w_j K[j, i]`` of the integrator (the stages' states, the 8th-order solution,
    the two error estimates, the dense output's extra stages and coefficients) becomes one
    expression with the nonzero weights as literals, in the order of the loop it replaces, so
    it gives the same floats for finite stages (a left-out ``0 * K`` adds zero) without loading a
    coefficient or counting through zeros. Regenerate with ``python -m omnitrack._tableau``;
    ``tests/core/test_integrator_tableau.py`` checks that ``_stages.py`` is this text.
    """
    def total(weights, rows):
        terms = [f"{float(w)!r} * K[{j}, i]" for j, w in zip(rows, weights) if w != 0.0]
        return " + ".join(terms)

    def stage_function(name, doc, table, first, offset):
        lines = [f"def {name}(s, y, h, K, out):", f'    """{doc}"""', "    n = y.size"]
        for row in range(first, table.shape[0]):
            lines += [f"    {'if' if row == first else 'elif'} s == {row}:", "        for i in range(n):",
                      f"            out[i] = y[i] + h * ({total(table[row, :row + offset], range(row + offset))})"]
        return lines

    lines = ['"""The sums of one Dormand-Prince 8(5,3) step, written out by ``_tableau.stage_source()``.',
             "",
             "Generated: do not edit (``python -m omnitrack._tableau`` writes it again). Each function",
             "takes the stage derivatives ``K`` (rows: stages, columns: components) of the step of size ``h``",
             'from ``y``; the weights are those of ``_tableau.py`` with the zeros left out.', '"""',
             "import numpy as np", "", ""]
    lines += stage_function("stage_state", "``out = y + h sum_j A[s, j] K[j]``, the state of stage ``s`` (1-11).",
                            A, 1, 0)
    lines += ["", "", "def solution(y, h, K, out):", '    """``out = y + h sum_j B[j] K[j]``, the 8th-order solution."""',
              "    for i in range(y.size):", f"        out[i] = y[i] + h * ({total(B, range(N_STAGES))})",
              "", "", "def error_norm(K, h, scale):",
              '    """The norm scipy\'s DOP853 accepts a step by: the 5th-order error estimate, corrected by',
              '    the 3rd-order one, in the components scaled by ``scale``."""',
              "    n = scale.size", "    err5 = 0.0", "    err3 = 0.0", "    for i in range(n):",
              f"        s5 = ({total(E5, range(N_STAGES + 1))}) / scale[i]",
              f"        s3 = ({total(E3, range(N_STAGES + 1))}) / scale[i]",
              "        err5 += s5 * s5", "        err3 += s3 * s3", "    if err5 == 0.0 and err3 == 0.0:",
              "        return 0.0", "    return abs(h) * err5 / np.sqrt((err5 + 0.01 * err3) * n)", "", ""]
    lines += stage_function("extra_stage_state",
                            "``out = y + h sum_j A_EXTRA[s, j] K[j]``, the state of the dense output's extra "
                            "stage ``s`` (0-2).", A_EXTRA, 0, N_STAGES + 1)
    lines += ["", "", "def dense_coefficients(y, y_new, f, h, K, F):",
              '    """The seven rows ``F`` of the step\'s 7th-order interpolant (as scipy\'s ``Dop853DenseOutput``)."""',
              "    for i in range(y.size):", "        dy = y_new[i] - y[i]", "        F[0, i] = dy",
              "        F[1, i] = h * f[i] - dy", f"        F[2, i] = 2.0 * dy - h * (K[{N_STAGES}, i] + f[i])"]
    lines += [f"        F[{3 + p}, i] = h * ({total(D[p], range(N_STAGES + 4))})" for p in range(4)]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import pathlib

    pathlib.Path(__file__).with_name("_stages.py").write_text(stage_source())
