/*  Simulator values of the knowledge base (included by taskgames.pl): simulator_value/3 and
    simulator_value_tt/3 over the bodies' compact value series (integers in millionths,
    read with arg/3), the rows' references for the answer writer (runner.pl), and the
    particles' values from the Python side.
*/

% --- simulator values -----------------------------------------------------------------------

value_function(position). value_function(orientation). value_function(lin_vel).
value_function(ang_vel). value_function(bbox). value_function(data).

%!  simulator_value(?F, ?T, ?TL) is nondet.
%   F is position(Obj, P), orientation(Obj, Q), lin_vel(Obj, V), ang_vel(Obj, W),
%   bbox(Obj, [Min, Max]) or data(Obj, D): the value holding at time T (sample-and-hold).
%   With T unbound, enumerates every stored state (T is its time).
simulator_value(F, T, TL) :-
    value_term(F, Fn, Obj, V),
    (   series(TL, Obj, N, Ts, D),
        (   var(T) -> between(1, N, K), arg(K, Ts, T)
        ;   num(T, VT), index_at(Ts, N, VT, K)
        ),
        row_value(Fn, TL, Obj, Ts, D, K, V)
    ;   py_object(TL, Obj),
        (   var(T) -> tl_span_(TL, T0, T1), py_rows(Fn, Obj, TL, T0, T1, Rows),
            member([T, V], Rows)
        ;   num(T, VT), py_rows(Fn, Obj, TL, VT, VT, [[_, V]|_])
        )
    ).

%!  simulator_value_tt(?F, ?I, ?TL) is nondet.
%   The values over interval I as a list: the state holding at I's begin and every later one
%   that begins before I's end. I unbound or half bound: the timeline's begin/end fill in.
simulator_value_tt(F, I, TL) :-
    value_term(F, Fn, Obj, Vs),
    (   series_span(TL, Obj, I, Ts, D, K0, K1),
        rows(K0, K1, Fn, TL, Obj, Ts, D, Vs),
        note_rows(Vs, Fn, TL, Obj, K0, K1)
    ;   particle_values(Fn, Obj, I, TL, Vs)
    ).

%   series_span(?TL, ?Obj, ?I, -Ts, -D, -K0, -K1): Obj's series in TL and the rows K0..K1 of
%   interval I (the state holding at its begin up to the last that begins before its end).
series_span(TL, Obj, I, Ts, D, K0, K1) :-
    series(TL, Obj, N, Ts, D),
    value_interval(I, TL, VB, VE),
    eps_(Eps),
    index_at_or_first(Ts, N, VB, K0),
    last_before(Ts, N, VE - Eps, K0, K1).

particle_values(Fn, Obj, I, TL, Vs) :-
    py_object(TL, Obj),
    value_interval(I, TL, VB, VE),
    py_rows(Fn, Obj, TL, VB, VE, Rows),
    findall(V, member([_, V], Rows), Vs).

%   simulator_value_tt/3 for a value that nothing in the query looks at (runner.pl
%   unseen_values/3): the caller fills a reference in from the index it wrote the facts from,
%   so a body's rows are not built here but their bounds bound to a fresh term, sent as the
%   same reference (IV-A's 7,350 data rows were most of its time in Prolog). Particles'
%   values come as from simulator_value_tt/3.
simulator_value_ref(F, I, TL) :-
    value_term(F, Fn, Obj, Vs),
    (   series_span(TL, Obj, I, Ts, D, K0, K1),
        (   nb_current(tg_rows, L0)
        ->  Vs = tg_rows(Fn, TL, Obj, K0, K1),
            b_setval(tg_rows, [r(Vs, Fn, TL, Obj, K0, K1)|L0])
        ;   rows(K0, K1, Fn, TL, Obj, Ts, D, Vs)
        )
    ;   particle_values(Fn, Obj, I, TL, Vs)
    ).

value_interval(I, TL, VB, VE) :-
    tl_span_(TL, T0, T1),
    (   var(I) -> I = [T0, T1] ; true ),
    (   I = [B, E] -> true ; type_error(interval, I) ),
    (   var(B) -> B = T0 ; true ),
    (   var(E) -> E = T1 ; true ),
    num(B, VB), num(E, VE).

%   Particles have no value series in Prolog (hundreds of them at 1 kHz would dominate the
%   load); their values come from the Python side's numpy arrays on demand.
py_object(TL, Obj) :-
    tl_particles(TL, Ps), ( var(Obj) -> member(Obj, Ps) ; memberchk(Obj, Ps) ).

py_rows(Fn, Obj, TL, B, E, Rows) :-
    % A fresh variable: pyswip hands a partly bound argument to Python as a plain list.
    catch(user:tg_py_rows(Fn, Obj, TL, B, E, R0), error(existence_error(_, _), _), fail),
    Rows = R0.

%   The rows' origin, for the answer writer (runner.pl): a binding that is this very list is
%   sent as a reference the caller fills in from the index it wrote the facts from, instead
%   of as text (SWI-Prolog writes about a million floats a second; the caller copies them).
note_rows(Vs, Fn, TL, Obj, K0, K1) :-
    (   Vs = [_|_], nb_current(tg_rows, L0)
    ->  b_setval(tg_rows, [r(Vs, Fn, TL, Obj, K0, K1)|L0])
    ;   true
    ).

rows(K, K1, _, _, _, _, _, []) :- K > K1, !.
rows(K, K1, Fn, TL, Obj, Ts, D, [V|Vs]) :-
    row_value(Fn, TL, Obj, Ts, D, K, V),
    K2 is K + 1,
    rows(K2, K1, Fn, TL, Obj, Ts, D, Vs).

value_term(F, Fn, Obj, V) :-
    (   var(F) -> value_function(Fn), F =.. [Fn, Obj, V]
    ;   F =.. [Fn, Obj, V], value_function(Fn) -> true
    ;   domain_error(simulator_function, F)
    ).

%   Last K with Ts[K] =< T + eps (binary search); fails when T is before the first state.
index_at(Ts, N, T, K) :- eps_(Eps), X is T + Eps, arg(1, Ts, T1), T1 =< X,
    bsearch(Ts, X, 1, N, K).
index_at_or_first(Ts, N, T, K) :- ( index_at(Ts, N, T, K0) -> K = K0 ; K = 1 ).

bsearch(_, _, L, H, L) :- L >= H, !.
bsearch(Ts, X, L, H, K) :-
    M is (L + H + 1) // 2, arg(M, Ts, TM),
    (   TM =< X -> bsearch(Ts, X, M, H, K) ; M1 is M - 1, bsearch(Ts, X, L, M1, K) ).

%   last_before(Ts, N, Lim, K0, K1): the last K >= K0 with Ts[K] < Lim, or K0.
last_before(Ts, N, Lim0, K0, K1) :- Lim is Lim0, K is K0 + 1,
    (   K0 < N, arg(K, Ts, TK), TK < Lim
    ->  X is Lim - 1.0e-12, L is K0 + 1, bsearch(Ts, X, L, N, K1)
    ;   K1 = K0
    ).

row_value(Fn, TL, Obj, Ts, D, K, V) :- O is (K - 1) * 19, row_value_(Fn, TL, Obj, Ts, D, K, O, V).

row_value_(position, _, _, _, D, _, O, [X, Y, Z]) :-
    I is O + 1, mu(I, D, X), J is O + 2, mu(J, D, Y), K is O + 3, mu(K, D, Z).
row_value_(orientation, _, _, _, D, _, O, [W, X, Y, Z]) :-
    I is O + 4, mu(I, D, W), J is O + 5, mu(J, D, X), K is O + 6, mu(K, D, Y),
    L is O + 7, mu(L, D, Z).
row_value_(lin_vel, _, _, _, D, _, O, V) :- vec(D, O, 8, 3, V).
row_value_(ang_vel, _, _, _, D, _, O, V) :- vec(D, O, 11, 3, V).
row_value_(bbox, _, _, _, D, _, O, [Lo, Hi]) :- vec(D, O, 14, 3, Lo), vec(D, O, 17, 3, Hi).
row_value_(data, TL, Obj, Ts, D, K, O, [T, [X, Y, Z], [QW, QX, QY, QZ], [VX, VY, VZ],
                                           [WX, WY, WZ], [[A, B, C], [E, F, G]], Cs]) :-
    arg(K, Ts, T),
    O1 is O + 1, mu(O1, D, X), O2 is O + 2, mu(O2, D, Y), O3 is O + 3, mu(O3, D, Z),
    O4 is O + 4, mu(O4, D, QW), O5 is O + 5, mu(O5, D, QX), O6 is O + 6, mu(O6, D, QY),
    O7 is O + 7, mu(O7, D, QZ), O8 is O + 8, mu(O8, D, VX), O9 is O + 9, mu(O9, D, VY),
    O10 is O + 10, mu(O10, D, VZ), O11 is O + 11, mu(O11, D, WX),
    O12 is O + 12, mu(O12, D, WY), O13 is O + 13, mu(O13, D, WZ),
    O14 is O + 14, mu(O14, D, A), O15 is O + 15, mu(O15, D, B), O16 is O + 16, mu(O16, D, C),
    O17 is O + 17, mu(O17, D, E), O18 is O + 18, mu(O18, D, F), O19 is O + 19, mu(O19, D, G),
    eps_(Eps),
    findall(Cn, ( bcontact(TL, Obj, Cn, Bc, Ec), T >= Bc - Eps, T < Ec - Eps ), Cs).

vec(D, O, From, Len, L) :- S is O + From, E is S + Len - 1, vec_(S, E, D, L).
vec_(S, E, _, []) :- S > E, !.
vec_(S, E, D, [X|Xs]) :- mu(S, D, X), S1 is S + 1, vec_(S1, E, D, Xs).

%   Series values are stored as integers in millionths (they were rounded to 6 decimals):
%   smaller facts, and K / 1.0e6 gives back exactly the float64 the index holds.
mu(I, D, X) :- arg(I, D, M), X is M / 1000000.0.
