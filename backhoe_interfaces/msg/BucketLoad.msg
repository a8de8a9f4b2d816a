# What the simulated bucket carries (backhoe_dynamics.terrain).
std_msgs/Header header
float64 volume     # m^3 of soil in the bucket, at most its heaped capacity
float64 mass       # kg: the volume at the soil's density, carried by the bucket link
float64 surcharge  # m^3 pushed ahead of a full bucket, dropped when it leaves the soil
float64 dumped     # m^3 poured out of the bucket since the start (or the last reset)
uint32 dumps       # how many times it has poured since then
