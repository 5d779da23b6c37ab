/*  taskgames knowledge base: timelines of recorded episodes as first-order facts.

    The Python side (taskgames.kb) writes every episode's fluents, events and compact value
    series into one temporary file and loads it with tg_load_facts/1 (read_term + assertz in
    one call, never one bridge call per fact). Queries run through tg_query/8 (runner.pl): parsed,
    checked against an allowlist (allowlist.pl), run under a time limit, answered as JSON.

    Intervals are lists [Begin, End] of seconds (closed; docs/timelines.md). Time comparisons
    use the tolerance eps/1.
*/

:- module(tg_kb,
          [ holds/3, holds_tt/3, simulator_value/3, simulator_value_tt/3,
            occurs/1, occurs/2, occurs/3, begin/2, end/2,
            timeline/1, timeline_info/3, timeline_info/4, timeline_object/3,
            hasType/2, partOf/2, subsetOf/2,
            before/2, after/2, meets/2, met_by/2, overlaps/2, overlapped_by/2,
            allen_starts/2, started_by/2, during/2, contains/2, allen_finishes/2,
            finished_by/2, equals/2, starts/2, finishes/2, cooccur/2, allen/3,
            interval_intersection/3, duration/2, eps/1
          ]).

% Arithmetic compiled inline: the interval relations are most of the cost of a large query.
:- set_prolog_flag(optimise, true).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(occurs)).
:- use_module(library(time)).
:- use_module(library(http/json)).

:- dynamic
    facts_file/1,       % the facts file loaded now (unloaded by tg_reset)
    rules_module/1,
    tl_span_/3.         % TL, Begin, End of each tl_info/6 fact, in its order (index_spans/0)

%   The facts themselves (tl_info/6, tl_object/3, tl_particles/2, has_type_/2, part_of_/2,
%   fl2/6, fl1/5, ev2/6, bcontact/5, series_n/3 + series_/5, tilt_n/4 + tilt_/6, eps_/1,
%   fl_name/1, fl1_name/1, ev_name/1) come from one generated clause file loaded into this
%   module (kb/facts.py writes it; a worker loads its quick-load-file compiled form).
%   series_n/3 and tilt_n/4 enumerate the series without copying their numbers.

%!  eps(-Eps) is det.
%   The time tolerance (s) of all interval relations.
eps(E) :- eps_(E).

% --- loading --------------------------------------------------------------------------------

%!  tg_reset is det.
%   Drop all facts (a new knowledge base replaces the old one).
%   fl2/6 is abolished too: unloaded, it kept the JIT indexes earlier queries had made, and
%   the next store's load-time lookup on 2 and 4 then used one of those (an index on 2).
tg_reset :-
    forall(retract(facts_file(F)), unload_file(F)),
    abolish(fl2/6), dynamic(fl2/6),
    retractall(tl_span_(_, _, _)),
    retractall(rules_module(_)).

%   tl_span_(TL, Begin, End) beside tl_info/6: asking tl_info/6 for a timeline's ends also
%   builds its condition list on the stack, and the pour rule asks begin/2 and end/2 once per
%   candidate pair of intervals (50,908 times over 80 episodes: 27 ms against 9).
%   The first JIT index fl2/6 gets also decides later ones: after queries that bound only a
%   particle (argument 2) had made that index, the pour rule's lookups by particle and
%   timeline (2 and 4) got an index on 4 alone and III-C took 1,000 ms instead of 100 in that
%   worker from then on. So a lookup on 2 and 4 is made first, at load, and makes that index.
index_spans :-
    retractall(tl_span_(_, _, _)),
    forall(tl_info(TL, _, _, _, B, E), assertz(tl_span_(TL, B, E))),
    (   fl2(N, A, _, TL, _, _) -> once(fl2(N, A, _, TL, _, _)) ; true ).


%!  tg_load_facts(+File) is det.
%   Load a facts file (File may be its .qlf); the facts go into this module.
tg_load_facts(File) :-
    load_files(File, [if(true), silent(true)]),
    (   file_name_extension(Base, qlf, File) -> file_name_extension(Base, pl, Src) ; Src = File ),
    assertz(facts_file(Src)),
    index_spans.

%!  tg_qcompile(+Src, +Tmp, +Qlf) is det.
%   Compile facts file Src to Qlf through the hard link Tmp (so that two workers compiling at
%   once never load a half-written file: the rename is atomic).
tg_qcompile(Src, Tmp, Qlf) :-
    link_file(Src, Tmp, hard),
    file_name_extension(Base, pl, Tmp), file_name_extension(Base, qlf, TmpQlf),
    setup_call_cleanup(true, qcompile(Tmp), delete_file(Tmp)),
    rename_file(TmpQlf, Qlf),
    forall(retract(facts_file(_)), true),
    assertz(facts_file(Tmp)),
    index_spans.

% Value series are compound terms t(T1..TN) and d(...) read with arg/3; calling the fact
% copies them (tens of microseconds for a body's series), which measured faster and smaller
% than keeping copies in global variables.
series(TL, Obj, N, Ts, D) :- series_n(TL, Obj, N), once(series_(TL, Obj, N, Ts, D)).
tilt(TL, Obj, N, Max, Ts, As) :- tilt_n(TL, Obj, N, Max), once(tilt_(TL, Obj, N, Max, Ts, As)).

% --- timelines ------------------------------------------------------------------------------

%!  timeline(?TL) is nondet.
timeline(TL) :- tl_span_(TL, _, _).

%!  timeline_info(?TL, ?Game, ?Condition) is nondet.
%   Condition is a list Key=Value, e.g. [viscosity=3, container=mug, fill_level=null].
timeline_info(TL, Game, Condition) :- tl_info(TL, Game, Condition, _, _, _).

%!  timeline_info(?TL, ?Game, ?Condition, ?Trial) is nondet.
timeline_info(TL, Game, Condition, Trial) :- tl_info(TL, Game, Condition, Trial, _, _).

%!  timeline_object(?TL, ?Name, ?Type) is nondet.
timeline_object(TL, Name, Type) :- tl_object(TL, Name, Type).
timeline_object(TL, Name, particle) :- tl_particles(TL, Ps), member(Name, Ps).

%!  begin(+TLorInterval, -Begin) is semidet.
%   Begin of a timeline, or of an interval [B, E]. No choice point is left (the pour rule
%   calls begin/2 and end/2 once per candidate pair of intervals).
begin(X, B) :- ( is_list(X) -> X = [B, _] ; tl_span_(X, B, _) ).

%!  end(+TLorInterval, -End) is semidet.
end(X, E) :- ( is_list(X) -> X = [_, E] ; tl_span_(X, _, E) ).

%!  hasType(?Obj, ?Type) is nondet.
hasType(Obj, Type) :- has_type_(Obj, Type).

%!  partOf(?Part, ?Whole) is nondet.
%   A particle is part of its liquid; a bound list of particles is when all its members are.
partOf(X, W) :- is_list(X), !, X = [P|_], part_of_(P, W),
    forall(member(Q, X), part_of_(Q, W)).
partOf(X, W) :- part_of_(X, W).

%!  subsetOf(?Sub, ?Set) is nondet.
%   Sets are lists of particle names; an atom stands for the singleton set of itself.
%   With Set bound and Sub unbound, Sub is Set itself, then (for a list) each single member.
%   With Set unbound the test is delayed until both are bound.
subsetOf(Y, X) :- var(X), !, when((nonvar(X), nonvar(Y)), subset_check(Y, X)).
subsetOf(Y, X) :- var(Y), !, ( Y = X ; is_list(X), member(Y, X) ).
subsetOf(Y, X) :- subset_check(Y, X).

subset_check(Y, X) :- as_set(Y, SY), as_set(X, SX), ord_subtract(SY, SX, []).

as_set(X, S) :- is_list(X), !, sort(X, S).
as_set(X, [X]).

% --- interval scopes ------------------------------------------------------------------------

num(X, V) :- number(X), !, V = X.
num(X, V) :- ground(X), V is X.

%   scope(?I, +B, +E): I unbound binds [B, E]; a bound [QB, QE] must lie in [B, E]; a half
%   bound interval takes the other end from [B, E].
scope(I, B, E) :- var(I), !, I = [B, E].
scope([QB, QE], B, E) :- var(QB), var(QE), !, QB = B, QE = E.
scope([QB, QE], B, E) :- !, eps_(Eps),
    (   var(QB) -> QB = B ; num(QB, VB), VB >= B - Eps, VB =< E + Eps ),
    (   var(QE) -> QE = E ; num(QE, VE), VE =< E + Eps, VE >= B - Eps ),
    (   number(QB), number(QE) -> QB =< QE + Eps ; true ).
scope(I, _, _) :- type_error(interval, I).

%   within(?I, +B, +E): the event interval [B, E] lies within the scope I; unbound ends are
%   open (and get bound to the event's).
within(I, B, E) :- var(I), !, I = [B, E].
within([QB, QE], B, E) :- !, eps_(Eps),
    (   var(QB) -> QB = B ; num(QB, VB), B >= VB - Eps ),
    (   var(QE) -> QE = E ; num(QE, VE), E =< VE + Eps ).
within(T, B, E) :- num(T, V), !, eps_(Eps), V >= B - Eps, V =< E + Eps.
within(I, _, _) :- type_error(interval, I).

% --- fluents and events ---------------------------------------------------------------------

%!  holds_tt(?F, ?I, ?TL) is nondet.
%   F holds throughout interval I of timeline TL. With I unbound, I is each maximal interval.
holds_tt(F, I, TL) :- var(F), !,
    (   fl2(N, A, B, TL, Bg, En), F =.. [N, A, B]
    ;   fl1(N, A, TL, Bg, En), F =.. [N, A]
    ;   ev2(N, A, B, TL, Bg, En), F =.. [N, A, B]
    ),
    scope(I, Bg, En).
%   in/2 first, without the dispatch of fluent_iv/4 (the pour rule asks it twice per
%   candidate), and an unbound I bound here: what scope/3 would do, one call less.
holds_tt(in(X, C), I, TL) :- !,
    (   is_list(X) -> set_in(X, C, TL, Bg, En) ; in_iv(X, C, TL, Bg, En) ),
    (   var(I) -> I = [Bg, En] ; scope(I, Bg, En) ).
holds_tt(F, I, TL) :- fluent_iv(F, TL, Bg, En),
    (   var(I) -> I = [Bg, En] ; scope(I, Bg, En) ).

fluent_iv(F, _, _, _) :- \+ callable(F), !, type_error(fluent, F).
fluent_iv(tilted(O, A), TL, B, E) :- !, tilted_iv(O, A, TL, B, E).
fluent_iv(tilted_x(O, A), TL, B, E) :- !, tilted_iv(O, A, TL, B, E).
%   contacts(O1, O2) of two named objects: timeline by timeline when TL is unbound (tl_span_/3
%   is in the facts' order), from bcontact/5 where both are bodies with series (what it
%   holds, both ways round), else through the index on fl2/6's arguments 2 and 4 made at
%   load (the other pair of the fluent unified after the call, so that no other index is
%   made). The answers come in the same order: a pair's fluent is stored one way round only
%   (o1 < o2). Not fl2(contacts, O1, O2, _, _, _): SWI-Prolog 9.0.4 listed a new index on
%   2+3 after the first such call but still walked every clause in the first five (over
%   1,000 episodes, 704,896 clauses: 230-350 ms each, then 1 ms), so that III-D's first
%   queries in a worker cost up to 7 times the later ones. With TL bound, that lookup made
%   an index on 3+4 (2.7 s over 1,000 episodes).
fluent_iv(contacts(O1, O2), TL, B, E) :- atom(O1), atom(O2), !,
    ( var(TL) -> tl_span_(TL, _, _) ; true ),
    (   O1 \== O2, series_n(TL, O1, _), series_n(TL, O2, _)
    ->  bcontact(TL, O1, O2, B, E)
    ;   (   fl2(contacts, O1, X, TL, B, E), X == O2
        ;   O1 \== O2, fl2(contacts, O2, X, TL, B, E), X == O1
        )
    ).
fluent_iv(contacts(O1, O2), TL, B, E) :- !,
    (   fl2(contacts, O1, O2, TL, B, E)
    ;   fl2(contacts, O2, O1, TL, B, E), O1 \== O2
    ).
fluent_iv(in(X, C), TL, B, E) :- !,
    (   is_list(X) -> set_in(X, C, TL, B, E) ; in_iv(X, C, TL, B, E) ).
fluent_iv(F, TL, B, E) :- compound(F), compound_name_arity(F, N, 2), !,
    arg(1, F, A1), arg(2, F, A2),
    (   fl_name(N) -> fl2(N, A1, A2, TL, B, E)
    ;   ev_name(N) -> ev2(N, A1, A2, TL, B, E)
    ;   user_holds_tt(F, [B, E], TL)
    ).
fluent_iv(F, TL, B, E) :- compound(F), compound_name_arity(F, N, 1), !,
    arg(1, F, A1),
    (   fl1_name(N) -> fl1(N, A1, TL, B, E)
    ;   user_holds_tt(F, [B, E], TL)
    ).
fluent_iv(F, TL, B, E) :- user_holds_tt(F, [B, E], TL).

%   The particles' in/2 facts are stored particle by particle (facts.py), so with neither
%   the object nor the timeline given the timelines are walked in order: answers come
%   timeline by timeline, as for every other fluent.
in_iv(X, C, TL, B, E) :-
    (   var(X), var(TL) -> tl_span_(TL, _, _) ; true ),
    fl2(in, X, C, TL, B, E).

%   fl_name/1, fl1_name/1, ev_name/1: the names of the stored fluents and events (written
%   by the loader), so a query dispatches on the name without leaving choice points behind.

user_holds_tt(F, I, TL) :-
    rules_module(M), current_predicate(M:user_holds_tt/3), M:user_holds_tt(F, I, TL).

%!  holds(?F, ?T, ?TL) is nondet.
%   F holds at time point T (closed intervals, within eps). With T unbound, T is the begin of
%   each maximal interval.
holds(F, T, TL) :- var(T), !, holds_tt(F, [T, _], TL).
holds(F, T, TL) :- num(T, V), !, eps_(Eps),
    holds_tt(F, [B, E], TL), V >= B - Eps, V =< E + Eps.
holds(_, T, _) :- type_error(time_point, T).

set_in(X, C, TL, B, E) :-
    X = [P|_], X \== [],
    (   var(TL) -> timeline(TL) ; true ),
    (   var(C) -> setof(C0, B0^E0^fl2(in, P, C0, TL, B0, E0), Cs), member(C, Cs) ; true ),
    tl_span_(TL, T0, T1),
    foldl(member_in(C, TL), X, [[T0, T1]], Ivs),
    member([B, E], Ivs).

member_in(C, TL, P, Acc, Out) :-
    findall([B, E], fl2(in, P, C, TL, B, E), L),
    iv_intersect(Acc, L, Out).

iv_intersect([], _, []) :- !.
iv_intersect(_, [], []) :- !.
iv_intersect([[B1, E1]|R1], [[B2, E2]|R2], Out) :-
    B is max(B1, B2), E is min(E1, E2),
    (   B =< E -> Out = [[B, E]|Rest] ; Out = Rest ),
    (   E1 < E2 -> iv_intersect(R1, [[B2, E2]|R2], Rest)
    ;   iv_intersect([[B1, E1]|R1], R2, Rest)
    ).

%   tilted(O, Angle): O's z axis is more than Angle (radians, may be an expression such as
%   pi/6) from the vertical. Intervals come from a scan of the stored tilt series.
tilted_iv(O, A0, TL, B, E) :-
    (   ground(A0) -> Ang is float(A0) ; instantiation_error(A0) ),
    tilt(TL, O, N, Max, Ts, As),
    Max > Ang,
    tl_span_(TL, _, TEnd),
    runs_above(1, N, Ts, As, Ang, TEnd, Runs),
    member(B-E, Runs).

runs_above(K, N, _, _, _, _, []) :- K > N, !.
runs_above(K, N, Ts, As, Ang, TEnd, Runs) :-
    mu(K, As, A),
    (   A > Ang
    ->  arg(K, Ts, B),
        K1 is K + 1,
        run_end(K1, N, Ts, As, Ang, TEnd, E, K2),
        Runs = [B-E|Rest],
        runs_above(K2, N, Ts, As, Ang, TEnd, Rest)
    ;   K1 is K + 1,
        runs_above(K1, N, Ts, As, Ang, TEnd, Runs)
    ).

run_end(K, N, _, _, _, TEnd, TEnd, K) :- K > N, !.
run_end(K, N, Ts, As, Ang, TEnd, E, K2) :-
    mu(K, As, A),
    (   A > Ang -> K1 is K + 1, run_end(K1, N, Ts, As, Ang, TEnd, E, K2)
    ;   arg(K, Ts, E), K2 is K + 1
    ).

%!  occurs(?Event) is nondet.
%   Event occurs in some timeline: detected events (grasp, release, pour, spill) and those
%   defined by rule files (clauses of occurs/1 in --rules files).
occurs(Ev) :- event_iv(Ev, _, _, _).
occurs(Ev) :- rules_module(M), current_predicate(M:user_occurs/1), M:user_occurs(Ev).

%!  occurs(?Event, ?TLorScope) is nondet.
%   With a timeline: Event occurs in it. With an interval [B, E] (either end may be unbound)
%   or a time point: an occurrence lies within that scope, in any timeline.
occurs(Ev, S) :- is_list(S), !, event_iv(Ev, _, B, E), within(S, B, E).
occurs(Ev, S) :- number(S), !, event_iv(Ev, _, B, E), within(S, B, E).
occurs(Ev, TL) :- event_iv(Ev, TL, _, _).

%!  occurs(?Event, ?Scope, ?TL) is nondet.
%   An occurrence of Event in TL lies within Scope; with Scope unbound it is bound to the
%   occurrence's interval.
occurs(Ev, S, TL) :- event_iv(Ev, TL, B, E), within(S, B, E).

event_iv(Ev, TL, B, E) :- var(Ev), !, ev2(N, A1, A2, TL, B, E), Ev =.. [N, A1, A2].
event_iv(Ev, TL, B, E) :- compound(Ev), compound_name_arity(Ev, N, 2), !,
    arg(1, Ev, A1), arg(2, Ev, A2), ev2(N, A1, A2, TL, B, E).

% --- interval relations (Allen, with tolerance eps) -----------------------------------------

iv(I, B, E) :- ( I = [B0, E0], num(B0, B), num(E0, E) -> true ; type_error(interval, I) ).
approx(A, B) :- eps_(E), abs(A - B) =< E.
prec(A, B) :- eps_(E), B - A > E.   % one difference, as approx/2: never both nor neither

before(I1, I2) :- iv(I1, _, E1), iv(I2, B2, _), prec(E1, B2).
after(I1, I2) :- before(I2, I1).
meets(I1, I2) :- iv(I1, _, E1), iv(I2, B2, _), approx(E1, B2).
met_by(I1, I2) :- meets(I2, I1).
overlaps(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), prec(B1, B2), prec(B2, E1), prec(E1, E2).
overlapped_by(I1, I2) :- overlaps(I2, I1).
allen_starts(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), approx(B1, B2), prec(E1, E2).
started_by(I1, I2) :- allen_starts(I2, I1).
during(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), prec(B2, B1), prec(E1, E2).
contains(I1, I2) :- during(I2, I1).
allen_finishes(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), prec(B2, B1), approx(E1, E2).
finished_by(I1, I2) :- allen_finishes(I2, I1).
equals(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), approx(B1, B2), approx(E1, E2).

%!  starts(+I1, +I2) is semidet.
%   The paper's starts: I1 begins when I2 begins and ends no later (Allen starts or equals).
starts([B1, E1], [B2, E2]) :-      % the common case first: four numbers, no conversion
    number(B1), number(E1), number(B2), number(E2), !,
    eps_(Eps), abs(B1 - B2) =< Eps, E1 =< E2 + Eps.
starts(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), eps_(Eps), approx(B1, B2), E1 =< E2 + Eps.
%!  finishes(+I1, +I2) is semidet.
%   The paper's finishes: I1 ends when I2 ends and begins no earlier (Allen finishes or equals).
finishes([B1, E1], [B2, E2]) :-
    number(B1), number(E1), number(B2), number(E2), !,
    eps_(Eps), abs(E1 - E2) =< Eps, B1 >= B2 - Eps.
finishes(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), eps_(Eps), approx(E1, E2), B1 >= B2 - Eps.
%!  cooccur(+I1, +I2) is semidet.
%   The intervals share more than eps of time (meeting intervals do not cooccur).
cooccur(I1, I2) :- iv(I1, B1, E1), iv(I2, B2, E2), prec(max(B1, B2), min(E1, E2)).

allen_rel(before). allen_rel(meets). allen_rel(overlaps). allen_rel(allen_starts).
allen_rel(during). allen_rel(allen_finishes). allen_rel(equals). allen_rel(after).
allen_rel(met_by). allen_rel(overlapped_by). allen_rel(started_by). allen_rel(contains).
allen_rel(finished_by).

%!  allen(?Rel, +I1, +I2) is nondet.
%   Rel is the Allen relation between I1 and I2 (one of the 13 names above).
allen(Rel, I1, I2) :- allen_rel(Rel), call(Rel, I1, I2).

%!  interval_intersection(+I1, +I2, -I) is semidet.
interval_intersection(I1, I2, [B, E]) :- iv(I1, B1, E1), iv(I2, B2, E2),
    B is max(B1, B2), E is min(E1, E2), B =< E.

%!  duration(+I, -D) is det.
duration(I, D) :- iv(I, B, E), D is E - B.

:- include(values).
:- include(runner).
