"""The OpenSim benches several test files share: a muscle between the ground and a body on a prescribed
SliderJoint, excited by a PrescribedController, and the Manager's run of it on a fixed grid; the rigid-tendon
Millard muscle on a free slider that the metabolics probes read, and the state put to it."""

from __future__ import annotations


def prescribed_slider(osim, length, default: float):
    """A Model with body "b" (1 kg) on SliderJoint "q" from the ground, its coordinate at ``default`` and
    prescribed by the Function ``length``: (model, body)."""
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("q", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    coordinate = joint.updCoordinate()
    coordinate.set_default_value(default)
    coordinate.setPrescribedFunction(length)
    coordinate.set_prescribed(True)
    model.addJoint(joint)
    return model, body


def attach(osim, model, body, muscle, path, excitation=None) -> None:
    """``muscle`` from the ground's origin to ``body``'s, excited by the Function ``excitation`` (a
    PrescribedController "u") if given; the connections finalized and the model saved to ``path``."""
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    if excitation is not None:
        controller = osim.PrescribedController()
        controller.setName("u")
        controller.addActuator(muscle)
        controller.prescribeControlForActuator(muscle.getName(), excitation)
        model.addController(controller)
    model.finalizeConnections()
    model.printToXML(str(path))


def manager_rows(osim, model, state, row, times, accuracy: float) -> list:
    """The Manager's run from ``state`` (RungeKuttaMerson at ``accuracy``): ``row(state)`` after
    realizeDynamics at each of ``times`` (s, from 0)."""
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.initialize(state)
    rows = []
    for t in times:
        if t > 0.0:
            state = manager.integrate(float(t))
        model.realizeDynamics(state)
        rows.append(row(state))
    return rows


def block_muscle(osim, max_force_N: float, optimal_m: float, vmax: float):
    """A Model with body "block" (1 kg) on a free SliderJoint "slide", and a Millard2012EquilibriumMuscle "m"
    (``max_force_N``, ``optimal_m``, tendon slack 0.2 m, no pennation) with a rigid tendon, max contraction velocity
    ``vmax`` and minimum activation 0 (Millard's default floor, 0.01, keeps a relaxed muscle above 1 W/kg) from the
    ground to the block: (model, joint, muscle)."""
    model = osim.Model()
    body = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("slide", model.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0), osim.Vec3(0))
    model.addJoint(joint)
    muscle = osim.Millard2012EquilibriumMuscle("m", max_force_N, optimal_m, 0.2, 0.0)
    muscle.set_ignore_tendon_compliance(True)
    muscle.set_max_contraction_velocity(vmax)
    muscle.set_minimum_activation(0.0)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    return model, joint, muscle


def put_state(model, coordinate, muscle, s, length: float, speed: float, activation: float, control: float) -> None:
    """State ``s`` at that coordinate value and speed, muscle activation and control (actuator 0), realized
    to Dynamics."""
    coordinate.setValue(s, length)
    coordinate.setSpeedValue(s, speed)
    muscle.setActivation(s, activation)
    model.realizeVelocity(s)
    controls = model.updControls(s)
    controls.set(0, control)
    model.setControls(s, controls)
    model.realizeDynamics(s)


def equilibrium(model, cls, activation: float):
    """A new state of ``model`` with its first muscle (safeDownCast to ``cls``) at ``activation``, from
    equilibrateMuscles, realized to Dynamics: (state, muscle)."""
    state = model.initSystem()
    muscle = cls.safeDownCast(model.getMuscles().get(0))
    muscle.setActivation(state, activation)
    model.equilibrateMuscles(state)
    model.realizeDynamics(state)
    return state, muscle
