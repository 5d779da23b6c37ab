/*  Sandboxed queries and rule files (included by taskgames.pl).

    Queries may come from other people. Every goal is checked by library(sandbox) before it
    runs: only pure computation and the knowledge base's own (read-only) predicates are
    allowed; shell/1, files, network, consult, assert/retract into the KB, ... are refused.
    Each query runs under call_with_time_limit/2. Rule files are read term by term (nothing in
    them is executed), directives are refused, and every clause body must pass the sandbox.
*/

:- multifile sandbox:safe_primitive/1.

sandbox:safe_primitive(tg_kb:holds(_,_,_)).
sandbox:safe_primitive(tg_kb:holds_tt(_,_,_)).
sandbox:safe_primitive(tg_kb:simulator_value(_,_,_)).
sandbox:safe_primitive(tg_kb:simulator_value_tt(_,_,_)).
sandbox:safe_primitive(tg_kb:occurs(_)).
sandbox:safe_primitive(tg_kb:occurs(_,_)).
sandbox:safe_primitive(tg_kb:occurs(_,_,_)).
sandbox:safe_primitive(tg_kb:begin(_,_)).
sandbox:safe_primitive(tg_kb:end(_,_)).
sandbox:safe_primitive(tg_kb:timeline(_)).
sandbox:safe_primitive(tg_kb:timeline_info(_,_,_)).
sandbox:safe_primitive(tg_kb:timeline_info(_,_,_,_)).
sandbox:safe_primitive(tg_kb:timeline_object(_,_,_)).
sandbox:safe_primitive(tg_kb:hasType(_,_)).
sandbox:safe_primitive(tg_kb:partOf(_,_)).
sandbox:safe_primitive(tg_kb:subsetOf(_,_)).
sandbox:safe_primitive(tg_kb:before(_,_)).
sandbox:safe_primitive(tg_kb:after(_,_)).
sandbox:safe_primitive(tg_kb:meets(_,_)).
sandbox:safe_primitive(tg_kb:met_by(_,_)).
sandbox:safe_primitive(tg_kb:overlaps(_,_)).
sandbox:safe_primitive(tg_kb:overlapped_by(_,_)).
sandbox:safe_primitive(tg_kb:allen_starts(_,_)).
sandbox:safe_primitive(tg_kb:started_by(_,_)).
sandbox:safe_primitive(tg_kb:during(_,_)).
sandbox:safe_primitive(tg_kb:contains(_,_)).
sandbox:safe_primitive(tg_kb:allen_finishes(_,_)).
sandbox:safe_primitive(tg_kb:finished_by(_,_)).
sandbox:safe_primitive(tg_kb:equals(_,_)).
sandbox:safe_primitive(tg_kb:starts(_,_)).
sandbox:safe_primitive(tg_kb:finishes(_,_)).
sandbox:safe_primitive(tg_kb:cooccur(_,_)).
sandbox:safe_primitive(tg_kb:allen(_,_,_)).
sandbox:safe_primitive(tg_kb:interval_intersection(_,_,_)).
sandbox:safe_primitive(tg_kb:duration(_,_)).
sandbox:safe_primitive(tg_kb:eps(_)).

%   Heads of rule-file clauses that extend the KB: occurs(E) :- ... adds events, and
%   holds_tt(F, I, TL) :- ... adds fluents (holds/3 follows from holds_tt/3).
hook_head(occurs(E), user_occurs(E)).
hook_head(holds_tt(F, I, TL), user_holds_tt(F, I, TL)).

%!  tg_new_module(+M) is det.
%   A fresh query module importing the KB's exported predicates (and nothing internal).
tg_new_module(M) :-
    module_property(tg_kb, exports(Ex)),
    forall(member(PI, Ex), @(import(tg_kb:PI), M)),
    retractall(rules_module(_)),
    assertz(rules_module(M)).

%!  tg_load_rules(+File, +M) is det.
%   Add the clauses of a rule file to query module M (see above); raises a clear error for a
%   directive, a redefinition of a KB or system predicate, or an unsafe body.
tg_load_rules(File, M) :-
    setup_call_cleanup(open(File, read, S, [encoding(utf8)]),
                       read_rules(S, File, M, Clauses),
                       close(S)),
    forall(member(C, Clauses), check_head(M, File, C)),
    maplist(add_rule(M), Clauses, Refs),
    catch(forall(member(C, Clauses), check_rule(M, File, C)), E,
          ( maplist(erase, Refs), throw(E) )).

read_rules(S, File, M, Clauses) :-
    read_term(S, T, [module(M), term_position(Pos)]),
    (   T == end_of_file
    ->  Clauses = []
    ;   T = (:- D)
    ->  stream_position_data(line_count, Pos, Line),
        format(string(Msg), "~w:~w: directives are not allowed in rule files (got :- ~q); \c
                             write only clauses", [File, Line, D]),
        throw(error(permission_error(execute, directive, D), context(tg_load_rules/2, Msg)))
    ;   Clauses = [T|Rest], read_rules(S, File, M, Rest)
    ).

clause_parts(C0, H0, B) :- ( C0 = (H0 :- B) -> true ; H0 = C0, B = true ).

add_rule(M, C0, Ref) :-
    clause_parts(C0, H0, B),
    (   hook_head(H0, H) -> true ; H = H0 ),
    functor(H, N, A),
    (   current_predicate(M:N/A) -> true ; dynamic(M:N/A) ),
    assertz(M:(H :- B), Ref).

check_head(M, File, C0) :-
    clause_parts(C0, H0, _),
    (   callable(H0) -> true
    ;   format(string(Msg), "~w: clause head ~q is not callable", [File, H0]),
        throw(error(type_error(callable, H0), context(tg_load_rules/2, Msg)))
    ),
    (   hook_head(H0, H) -> true ; H = H0 ),
    functor(H, N, A), PI = N/A,
    (   hook_head(H0, _) -> true
    ;   ( module_property(tg_kb, exports(Ex)), memberchk(PI, Ex)
        ; predicate_property(system:H, defined)
        ; predicate_property(M:H, imported_from(_))
        )
    ->  format(string(Msg), "~w: ~w is a built-in or knowledge base predicate and cannot be \c
                             redefined; choose another name", [File, PI]),
        throw(error(permission_error(modify, static_procedure, PI),
                    context(tg_load_rules/2, Msg)))
    ;   true
    ).

check_rule(M, File, C) :-
    clause_parts(C, _, B),
    catch(( no_db_change(B), safe_goal(M:B) ), E, true),
    (   var(E) -> true
    ;   error_text(E, Why),
        format(string(Msg), "~w: the rule ~q is refused: ~w", [File, C, Why]),
        throw(error(permission_error(load, rule, C), context(tg_load_rules/2, Msg)))
    ).

%!  tg_query(+Text, +M, +Seconds, +MaxAnswers, -Json) is det.
%   Parse Text as a goal, check it with the sandbox, run it in module M under a time limit,
%   and answer a JSON string: {"answers": [{Var: Value}], "truncated": bool} or
%   {"error": Message, "kind": Kind}.
tg_query(Text, M, Seconds, Max, Json) :-
    catch(run_query(Text, M, Seconds, Max, Bs, L, Trunc), E, true),
    (   var(E)
    ->  with_output_to(string(Json), emit_answers(L, Trunc))
    ;   error_json(E, J),
        with_output_to(string(Json), json_write(current_output, J, [width(0)]))
    ),
    ignore(Bs = []).

run_query(Text, M, Seconds, Max, Bs, L, Trunc) :-
    term_string(G, Text, [variable_names(Bs0), module(M)]),
    (   callable(G) -> true ; type_error(callable, G) ),
    exclude(anonymous, Bs0, Bs),
    no_db_change(G),
    safe_goal(M:G),
    % Whatever the goal prints is dropped: answers are the bindings.
    with_output_to(string(_),
                   call_with_time_limit(Seconds, findall(Bs, limit(Max, M:G), L))),
    length(L, Len),
    (   Len >= Max -> Trunc = true ; Trunc = false ).

%   JSON written straight from the answers (json_write/3 on a converted term is several
%   times slower for long lists of numbers): {"answers": [{Var: Value}], "truncated": Bool}.
emit_answers(L, Trunc) :-
    write('{"answers":['), emit_list(L, emit_answer), format('],"truncated":~w}', [Trunc]).

emit_answer(Bs) :- write('{'), emit_list(Bs, emit_pair), write('}').
emit_pair(N=V) :- emit_string(N), write(':'), emit(V).

emit_list([], _).
emit_list([X|Xs], P) :- call(P, X), emit_rest(Xs, P).
emit_rest([], _).
emit_rest([X|Xs], P) :- write(','), call(P, X), emit_rest(Xs, P).

emit(V) :- var(V), !, write(null).
emit(V) :- number(V), !,
    (   float(V), ( V =\= V ; abs(V) =:= inf ) -> write(null) ; write(V) ).
emit([]) :- !, write('[]').
emit(null) :- !, write(null).
emit(V) :- atom(V), !, emit_string(V).
emit(V) :- string(V), !, emit_string(V).
emit(V) :- is_list(V), V = [_|_], maplist(key_value, V), !,
    write('{'), emit_list(V, emit_pair), write('}').
emit(V) :- is_list(V), !, write('['), emit_list(V, emit), write(']').
emit(V) :- term_string(V, S, [quoted(true)]), emit_string(S).

emit_string(A) :- atom_string(A, S), json_write(current_output, S).

%   Queries and rules read the knowledge base; they never change any database. (The sandbox
%   alone would let a goal assert into scratch predicates of its own module.) Module-qualified
%   goals are refused too: they could reach the KB's internal loaders.
no_db_change(G) :-
    (   sub_term(T, G), compound(T), T = (_:_)
    ->  throw(error(permission_error(call, sandboxed, T), no_db_change))
    ;   true
    ),
    (   sub_term(T, G), callable(T), functor(T, N, A),
        memberchk(N/A, [assert/1, asserta/1, assertz/1, asserta/2, assertz/2, retract/1,
                        retractall/1, abolish/1, abolish/2, erase/1, recorda/2, recorda/3,
                        recordz/2, recordz/3, flag/3, nb_setval/2, b_setval/2,
                        (dynamic)/1, compile_predicates/1])
    ->  throw(error(permission_error(call, sandboxed, T), no_db_change))
    ;   true
    ).

key_value(K=_) :- atom(K).

anonymous(Name=_) :- sub_atom(Name, 0, 1, _, '_').


rules_error(error(_, C), Msg) :- nonvar(C), C = context(tg_load_rules/2, Msg), string(Msg).

error_json(E, json([error=Msg, kind=Kind])) :- error_kind(E, Kind), error_text(E, Msg).

error_kind(time_limit_exceeded, timeout) :- !.
error_kind(E, rules) :- rules_error(E, _), !.
error_kind(error(syntax_error(_), _), syntax) :- !.
error_kind(error(permission_error(call, sandboxed, _), _), sandbox) :- !.
error_kind(error(existence_error(procedure, _), _), unknown_predicate) :- !.
error_kind(error(instantiation_error, C), sandbox) :- nonvar(C), C = sandbox(_, _), !.
error_kind(error(permission_error(modify, static_procedure, _), _), sandbox) :- !.
error_kind(error(instantiation_error, _), instantiation) :- !.
error_kind(error(type_error(_, _), _), type) :- !.
error_kind(error(domain_error(_, _), _), domain) :- !.
error_kind(_, error).

error_text(time_limit_exceeded, "the query exceeded its time limit; bind the timeline or \c
                                 the objects to narrow it, or raise the timeout") :- !.
error_text(error(syntax_error(What), string(S, Pos)), Msg) :- !,
    sub_string(S, 0, Pos, _, Before), sub_string(S, Pos, _, 0, After0),
    ( sub_string(After0, _, 3, 0, " . ") -> sub_string(After0, 0, _, 3, After) ; After = After0 ),
    format(string(Msg), "syntax error: ~w at character ~w: ~s<here>~s", [What, Pos, Before,
                                                                       After]).
error_text(error(syntax_error(What), _), Msg) :- !,
    format(string(Msg), "syntax error: ~w", [What]).
error_text(error(permission_error(call, sandboxed, M:G), no_db_change), Msg) :- !,
    format(string(Msg), "refused by the sandbox: module-qualified goals such as ~q are not \c
                         allowed in queries; call the knowledge base's predicates directly",
           [M:G]).
error_text(error(permission_error(call, sandboxed, G), _), Msg) :- !,
    (   callable(G) -> functor(G, N, A), PI = N/A ; PI = G ),
    format(string(Msg), "refused by the sandbox: ~q is not allowed in queries (the operating \c
                         system, files, the network, loading code and changing the knowledge \c
                         base are off limits)", [PI]).
error_text(E, Msg) :- rules_error(E, Msg), !.
error_text(error(instantiation_error, C), Msg) :- nonvar(C), C = sandbox(G, _), !,
    format(string(Msg), "refused by the sandbox: cannot tell which predicate ~q calls (a goal \c
                         built at run time); write the goal out", [G]).
error_text(error(permission_error(modify, static_procedure, PI), _), Msg) :- !,
    format(string(Msg), "refused by the sandbox: ~q belongs to the knowledge base and cannot \c
                         be changed", [PI]).
error_text(error(existence_error(procedure, PI0), _), Msg) :- !,
    strip_module(PI0, _, PI1),
    (   PI1 = N/A -> PI = N/A ; callable(PI1) -> functor(PI1, N, A), PI = N/A ; PI = PI1 ),
    format(string(Msg), "unknown predicate ~q; the knowledge base defines holds/3, \c
                         holds_tt/3, simulator_value/3, simulator_value_tt/3, occurs/1-3, \c
                         the interval relations ... (docs/timelines.md)", [PI]).
error_text(E, Msg) :-
    catch(( '$messages':translate_message(E, Lines, []),
            with_output_to(string(Msg0), print_message_lines(current_output, '', Lines)) ),
          _, fail), !,
    normalize_space(string(Msg), Msg0).
error_text(E, Msg) :- format(string(Msg), "~q", [E]).

%!  tg_load_rules_json(+File, +M, -Json) is det.
%   tg_load_rules/2 answering {"ok": true} or {"error": Message, "kind": Kind}.
tg_load_rules_json(File, M, Json) :-
    catch(( tg_load_rules(File, M), J = json([ok = @(true)]) ), E, error_json(E, J)),
    with_output_to(string(Json), json_write(current_output, J, [width(0)])).
